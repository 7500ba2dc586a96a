"""Internal. Studies: a problem on a mesh and its alpha sweep (study), Monte-Carlo
(montecarlo), the co-state check (verify), the paper's Problems 1 and 2 (frontier), whole
runs as the commands perform them (runs) and run configurations (batch)."""

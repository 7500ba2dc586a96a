"""Internal. The numerics: the collocation mesh and polynomials (collocation,
control_signal), the transcription interface and its Radau scheme (transcription, radau),
IPOPT's policy (nlp_policy), the solved alpha (solution), and the error estimate and mesh
refinement (accuracy, refine, refinement)."""

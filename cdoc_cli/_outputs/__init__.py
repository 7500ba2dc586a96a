"""Internal. Outputs: tables and figures (tables, plots), results folders (store, safefs),
`cdoc diff` and report.md (regression, report) and `cdoc show` (describe, notation)."""

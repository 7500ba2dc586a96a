"""Internal. Replays of a solved control on perturbed models: the control-law seam
(control_law), the adaptive reference replay (simulate), the fixed-step Monte-Carlo replay
(fastreplay) and its compiled C (compiled)."""

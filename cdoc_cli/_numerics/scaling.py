"""Automatic scaling of an NLP: IPOPT sees (w - shift) / scale and g / row scale.

Engineers write problems in the units they think in: a radius that moves between 1.0048
and 1.0191 Earth radii, a heat-rate limit of 4e5 W/m^2, an angle of attack in degrees.
IPOPT is not invariant to that: its bound pushes, the regularisation of its Newton
systems, the merit of its line search and its stopping test all compare numbers of
different variables and constraints. So every NLP variable is mapped onto about unit size
and every constraint onto about unit sensitivity, the way GPOPS-II and SOCS do it
(Betts, Practical Methods, section 4.8):

- a named variable (a state, a control, the final time) from its bounds where both are
  finite and not far wider than the values its guess takes (SPAN_LIMIT), else from the
  spread of its guess, else from its size; a shift puts the middle of that range at 0;
  one already of about unit size (UNIT_BAND) is left as written;
- the co-states by their size along the guessed path (their equations, linear in them,
  integrated backwards from lambda(tf) = phi_x, mu(tf) = phi_p);
- a collocation defect and a terminal condition in the units of its state (their rows
  divided by the state's scale); every other constraint by the largest entry of its
  Jacobian rows, in the scaled variables, at the guess.

The objective is not scaled (IPOPT's own gradient-based scaling treats it), so the
complementarity products z s, and with them the barrier gap, are the same in both forms.
`NlpScaling` maps points, bounds and multipliers between the two forms; `NlpPolicy` takes
one and speaks the unscaled form to everyone else. `transcription.scaling: none` turns it
off (the NLP as written); `scale:` on a state or control replaces its automatic scale.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as cs
import numpy as np

# Bounds wider than this many times the largest value of the guess say nothing of a
# variable's size (a mass bounded by [0, 1e6] that stays near 1): its guess decides.
SPAN_LIMIT = 10.0
# A variable (or constraint) whose scale and size are both within this factor of 1 is
# left as written: scaling it gains nothing, and IPOPT's path would still move (the
# hanging chain, u ~ 2: 786 iterations to a spurious optimum scaled by 2, 42 as written).
UNIT_BAND = 10.0
# A guess that varies by less than this share of its size gives its size as the scale,
# not its spread (a spread that small says more about the guess than the solution).
SPREAD_FLOOR = 1e-3
# Scales kept within these (a guard against a zero, tiny or runaway guess).
SMALLEST, LARGEST = 1e-9, 1e9


def named_scale(lower: float, upper: float, values: np.ndarray,
                override: float | None = None) -> tuple[float, float]:
    """(scale, shift) of one named variable from its bounds, the values the guess gives
    it and the user's `scale:` (which keeps the automatic shift only where the bounds are
    used)."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    size = float(np.max(np.abs(values), initial=0.0))
    spread = float(np.ptp(values)) if values.size else 0.0
    bounded = np.isfinite(lower) and np.isfinite(upper) and upper > lower
    span = upper - lower if bounded else np.inf
    if bounded and (size == 0.0 or span <= SPAN_LIMIT * size):
        scale, shift = span, 0.5 * (lower + upper)
    elif spread > SPREAD_FLOOR * size:
        scale, shift = spread, 0.5 * (float(values.min()) + float(values.max()))
    else:
        scale, shift = (size if size > 0 else 1.0), 0.0
    if override is not None:
        return _clip(float(override)), (0.5 * (lower + upper) if bounded else 0.0)
    if near_unit(scale) == 1.0 and size <= UNIT_BAND:
        return 1.0, 0.0
    return _clip(scale), shift


def near_unit(scale: float) -> float:
    """`scale`, or 1 where it is within UNIT_BAND of 1 (or not a scale at all)."""
    scale = _clip(scale)
    return 1.0 if 1.0 / UNIT_BAND <= scale <= UNIT_BAND else scale


def _clip(scale: float) -> float:
    if not np.isfinite(scale) or scale <= 0:
        return 1.0
    return float(np.clip(scale, SMALLEST, LARGEST))


def row_scales(entries: np.ndarray) -> float:
    """One scale for a constraint of many rows from the |entries| of its Jacobian in the
    scaled variables: the largest (1 where there is none, or it is 0 or not finite)."""
    entries = entries[np.isfinite(entries)]
    largest = float(np.max(entries, initial=0.0))
    return near_unit(largest) if largest > 0 else 1.0


@dataclass(frozen=True)
class NlpScaling:
    """w = scale * w_s + shift, g = row_scale * g_s; the objective as it is."""

    scale: np.ndarray
    shift: np.ndarray
    row_scale: np.ndarray

    def nlp(self, nlp: dict) -> dict:
        """The scaled NLP of CasADi's dict (x, p, f, g), for SX and MX graphs alike."""
        x = nlp["x"]
        symbolic = cs.SX if isinstance(x, cs.SX) else cs.MX
        scaled = symbolic.sym("w_scaled", x.numel())
        original = cs.Function("unscaled", [x, nlp["p"]], [nlp["f"], nlp["g"]])
        f, g = original(cs.DM(self.scale) * scaled + cs.DM(self.shift), nlp["p"])
        return {"x": scaled, "p": nlp["p"], "f": f, "g": g / cs.DM(self.row_scale)}

    # points and bounds
    def to_scaled(self, w) -> np.ndarray:
        return (_array(w, self.scale.size) - self.shift) / self.scale

    def from_scaled(self, w) -> np.ndarray:
        return self.scale * _array(w, self.scale.size) + self.shift

    def rows_to_scaled(self, g) -> np.ndarray:
        return _array(g, self.row_scale.size) / self.row_scale

    # multipliers: the Lagrangian f + lam_g' g + lam_x' w is the same in both forms
    def lam_x_to_scaled(self, lam) -> np.ndarray:
        return _array(lam, self.scale.size) * self.scale

    def lam_x_from_scaled(self, lam) -> np.ndarray:
        return _array(lam, self.scale.size) / self.scale

    def lam_g_to_scaled(self, lam) -> np.ndarray:
        return _array(lam, self.row_scale.size) * self.row_scale

    def lam_g_from_scaled(self, lam) -> np.ndarray:
        return _array(lam, self.row_scale.size) / self.row_scale

    def arguments(self, arguments: dict) -> dict:
        """nlpsol's arguments (x0, bounds, multipliers; p as it is) in the scaled form."""
        convert = {"x0": self.to_scaled, "lbx": self.to_scaled, "ubx": self.to_scaled,
                   "lbg": self.rows_to_scaled, "ubg": self.rows_to_scaled,
                   "lam_x0": self.lam_x_to_scaled, "lam_g0": self.lam_g_to_scaled}
        return {key: convert[key](value) if key in convert and value is not None else value
                for key, value in arguments.items()}


def _array(values, size: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(values, dtype=float).ravel(), (size,))

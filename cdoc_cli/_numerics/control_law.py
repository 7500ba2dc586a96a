"""How a replay applies a solved control: the seam between the control a solve found and
the u(t, x) that a replay integrates.

Every replay (the adaptive reference in `simulate`, the fixed-step one in `fastreplay`, its
compiled C, the CVODES check of J) evaluates the solved control polynomial u_ref(t) on each
segment in its own arithmetic, numbers or CasADi symbols, exactly as before, and asks the
law for the control it applies: `law.apply(u_ref, x, t)`: in numbers u_ref is (m, 1) and x
is (n, S), a column per draw, and the result (m, 1) or (m, S); in symbols u_ref is an
m-vector and x an n-vector; t is the time. A law is one small class:

    class Offset(OpenLoop):
        def __init__(self, signal, c):
            super().__init__(signal)
            self.c = c
            self.key = ("offset", c)

        def apply(self, u_ref, x, t):
            return u_ref + self.c

`key` names what the law computes, so a replay graph built for one law is not reused for
another. Laws are picklable (Monte-Carlo tasks carry them to worker processes). OpenLoop,
today's law, returns u_ref itself: the same operations, so the same bits, as before.
"""

from __future__ import annotations

from typing import Any

from .control_signal import ControlSignal, Pieces


class ControlLaw:
    """u = apply(u_ref(t), x, t) on the pieces of a solved control `signal`."""

    key: tuple = ("law",)

    def __init__(self, signal: ControlSignal):
        self.signal = signal

    # what a replay reads of the reference signal, as ControlSignal gives it
    @property
    def pieces(self):
        return self.signal.pieces

    @property
    def t0(self) -> float:
        return self.signal.t0

    @property
    def tf(self) -> float:
        return self.signal.tf

    @property
    def values(self):
        return self.signal.values

    def segment(self, k: int):
        return self.signal.segment(k)

    def reference(self, t):
        """u_ref at the times t, (m, len(t)); held constant beyond [t0, tf]."""
        return self.signal(t)

    def apply(self, u_ref: Any, x: Any, t: Any) -> Any:
        """The applied control from the reference u_ref (m rows), the states x and t; works
        on numpy arrays (a column per draw) and on CasADi symbols alike."""
        raise NotImplementedError

    def on_segment(self, k: int | None):
        """`apply` as segment k of the signal's pieces sees it (k None: past tf). A law that
        jumps at the breakpoints (a gain designed segment by segment) returns each segment's own,
        so a replay never evaluates one segment's law at another's end."""
        return self.apply

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.pieces.describe()})"


class OpenLoop(ControlLaw):
    """The solved control as it is: u = u_ref(t), whatever the state."""

    key = ("open loop",)

    @staticmethod
    def apply(u_ref: Any, x: Any, t: Any) -> Any:  # static: the class itself is a law kind
        return u_ref


class Hold(OpenLoop):
    """The solved control sampled at `samples` equal steps of [t0, tf] and held: u = u_ref(t_k)
    on [t_k, t_k+1), as a digital controller applies it. The held signal is piecewise constant
    on pieces of its own, so every replay restarts at its jumps."""

    def __init__(self, solved: ControlSignal, samples: int):
        import numpy as np

        times = np.linspace(solved.t0, solved.tf, samples + 1)
        super().__init__(ControlSignal(Pieces.held(times), solved(times[:-1])))
        self.samples = samples
        self.key: tuple = ("hold", samples)


def open_loop(signal: ControlSignal, settings: Any = None) -> ControlLaw:
    """montecarlo.law open: the solved control as it is."""
    return OpenLoop(signal)


def held(signal: ControlSignal, settings: Any) -> ControlLaw:
    """montecarlo.law hold: the solved control held over montecarlo.hold_samples steps."""
    return Hold(signal, settings.hold_samples)


def law_label(law: ControlLaw) -> str:
    """What montecarlo_summary.csv's `law` says was applied: open, hold N, or the key of a
    law of the caller's."""
    key = getattr(law, "key", ("law",))
    if key == OpenLoop.key:
        return "open"
    return " ".join(str(part) for part in key[:2])


Control = ControlSignal | ControlLaw  # what a replay takes: a law, or a signal (open loop)


def as_law(control: Control) -> ControlLaw:
    """A law as given, or the open-loop law of a control signal."""
    return control if isinstance(control, ControlLaw) else OpenLoop(control)


class Clipped(OpenLoop):
    """The solved control held to its bounds, as an actuator would apply it:
    u = min(max(u_ref, lower), upper). Between collocation points a control polynomial can
    pass its bound (a switch or a bound exit inside a segment); the nominal replay that
    confirms J (Refinement.judge) uses this law, so such an excess shows as a J that does
    not replay."""

    def __init__(self, signal: ControlSignal, lower, upper):
        import numpy as np

        super().__init__(signal)
        self.lower = np.asarray(lower, dtype=float).reshape(-1, 1)
        self.upper = np.asarray(upper, dtype=float).reshape(-1, 1)
        self.key: tuple = ("clipped", tuple(self.lower.ravel()), tuple(self.upper.ravel()))

    def apply(self, u_ref: Any, x: Any, t: Any) -> Any:  # type: ignore[override]
        import numpy as np

        if isinstance(u_ref, np.ndarray):
            return np.minimum(np.maximum(u_ref, self.lower), self.upper)
        import casadi as cs

        return cs.fmin(cs.fmax(u_ref, cs.DM(self.lower)), cs.DM(self.upper))

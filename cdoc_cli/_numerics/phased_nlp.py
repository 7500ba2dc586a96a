"""The NLP of a multi-phase problem: each phase's own transcription, joined at the links.

Every phase is transcribed as a problem of its own on its own mesh (x(t0) free after the
first, x(tf) free before the last), and the joined NLP is their variables, constraints
and objectives side by side, with alpha and p shared, plus at each join from phase a to
phase b (x+ = g(x-, p), g the identity for a continuous state):

    x_b(t0) = g(x_a(tf), p)
    lambda_a(tf) = g_x' lambda_b(t0)
    mu_a(tf) = mu_b(t0) + g_p' lambda_b(t0)

in place of phase a's own terminal conditions lambda_a(tf) = 0, mu_a(tf) = 0: the cost-to-go
of the joined problem for the controls held fixed, differentiated through the join
(docs/phases.md). So mu_1(t0) is dJ/dp of the whole problem and the penalty
alpha * integral of mu' W mu runs over every phase. Each phase's automatic scaling is
kept, the join's rows in the units of the variables they fix.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import casadi as cs
import numpy as np

from .._model.joins import stop_factor_function, stop_gradients
from .nlp_policy import NlpPolicy, Outcome, SolverOptions
from .scaling import NlpScaling
from .solution import Solution


@dataclass(frozen=True)
class PhasedSolution:
    """One solved alpha of a multi-phase problem: a Solution per phase."""

    alpha: float
    status: str
    phases: list[Solution]
    J: float
    J_s: float
    sensitivity: float
    iterations: int
    solve_s: float
    return_status: str = ""
    message: str = ""
    mu0: np.ndarray = field(default_factory=lambda: np.zeros(0))
    mu0_error: np.ndarray = field(default_factory=lambda: np.zeros(0))
    error_estimate: float = float("nan")
    warm: dict = field(default_factory=dict, repr=False)

    @property
    def solved(self) -> bool:
        return self.status == "solved"

    @property
    def converged(self) -> bool:
        return self.status in ("solved", "inaccurate")

    @property
    def tf(self) -> float:
        return self.phases[-1].tf

    @property
    def joins(self) -> list[float]:
        return [phase.tf for phase in self.phases[:-1]]


class PhasedNlp:
    """The joined NLP of `transcriptions` (one per phase, each a RadauTranscription on its
    phase's mesh) with `jumps[j]` (x-, p) -> x+ at join j."""

    def __init__(self, transcriptions: list, jumps: list[cs.Function],
                 solver: SolverOptions, durations: list | None = None):
        self.transcriptions = transcriptions
        first = transcriptions[0]
        self.augmented = [t.augmented for t in transcriptions]
        problem = first.problem
        n, nz = problem.n, first.nz
        alpha, P = cs.SX.sym("alpha"), cs.SX.sym("P", problem.l)
        par = cs.vertcat(alpha, P)
        pieces, objectives, constraints = [], [], []
        lbg, ubg = [], []
        self.offsets, self.rows = [0], [0]
        for k, t in enumerate(transcriptions):
            w = cs.SX.sym(f"w{k}", t.variable_count)
            f, g = cs.Function("phase", [t.nlp["x"], t.nlp["p"]], [t.nlp["f"], t.nlp["g"]])(
                w, par)
            pieces.append(w)
            objectives.append(f)
            constraints.append(g)
            low, high = t.lbg.copy(), t.ubg.copy()
            if k < len(transcriptions) - 1:  # its terminal conditions are the join's
                for row, (label, _) in enumerate(t.constraint_labels):
                    if label.startswith("terminal condition of "):
                        low[row], high[row] = -np.inf, np.inf
            lbg.append(low)
            ubg.append(high)
            self.offsets.append(self.offsets[-1] + t.variable_count)
            self.rows.append(self.rows[-1] + t.constraint_count)
        self.labels = [(f"phase {k + 1}: {label}", t) for k, tr in enumerate(transcriptions)
                       for label, t in tr.constraint_labels]
        link_rows, link_scale = [], []
        for j, jump in enumerate(jumps):
            a, b = transcriptions[j], transcriptions[j + 1]
            nodes_a = a.layout.node_count
            z_end = pieces[j][nz * (nodes_a - 1):nz * nodes_a]
            z_start = pieces[j + 1][:nz]
            x_minus = z_end[:n]
            x_plus = jump(x_minus, P)
            G_x, G_p = cs.jacobian(x_plus, x_minus), cs.jacobian(x_plus, P)
            lam_rows = self.augmented[j].lambda_rows
            mu_rows = self.augmented[j].mu_rows
            lam_b = z_start[self.augmented[j + 1].lambda_rows]
            mu_b = z_start[self.augmented[j + 1].mu_rows]
            lam_a = cs.mtimes(G_x.T, lam_b)
            mu_a = mu_b + cs.mtimes(G_p.T, lam_b)
            if a.problem.stop is not None:  # an event join: its stopping-condition terms
                c, s_x, s_p = self._stop_terms(j, a, b, pieces, x_minus, z_start[:n], lam_b,
                                               P, jumps[j])
                lam_a, mu_a = lam_a - c * s_x.T, mu_a - c * s_p.T
            link_rows += [z_start[:n] - x_plus, z_end[lam_rows] - lam_a,
                          z_end[mu_rows] - mu_a]
            where = a.mesh.tf  # the reference join time (a free final time scales it)
            names = [*problem.states, *[a.augmented_names[r] for r in lam_rows],
                     *[a.augmented_names[r] for r in mu_rows]]
            self.labels += [(f"join {j + 1}: the link of {name}", where) for name in names]
            scales = b.scaling.scale[:nz] if b.scaling is not None else np.ones(nz)
            scales_a = a.scaling.scale[:nz] if a.scaling is not None else np.ones(nz)
            link_scale += [scales[:n], scales_a[lam_rows], scales_a[mu_rows]]
            if b.free_start:  # a free join: phase b starts when phase a ends
                end = pieces[j][-2] if a.free_start else pieces[j][-1]
                link_rows.append(pieces[j + 1][-1] - end)
                link_scale.append(b.scaling.scale[-1:] if b.scaling is not None
                                  else np.ones(1))
                self.labels.append((f"join {j + 1}: the join time", where))
        links = cs.vertcat(*link_rows)
        count = int(links.numel())
        spans, span_lower, span_upper = [], [], []
        for k, bounds in enumerate(durations or []):
            if bounds is None:
                continue
            t = transcriptions[k]
            end = (pieces[k][-2] if t.free_start else pieces[k][-1]) if t.free_time \
                else t.mesh.tf
            start = pieces[k][-1] if t.free_start else t.mesh.t0
            spans.append(end - start)
            span_lower.append(bounds[0])
            span_upper.append(bounds[1])
            link_scale.append(np.ones(1))
            self.labels.append((f"phase {k + 1}: its duration", t.mesh.tf))
        links = cs.vertcat(links, *spans)
        w = cs.vertcat(*pieces)
        g = cs.vertcat(*constraints, links)
        f = sum(objectives[1:], objectives[0])
        self.lbg = np.concatenate([*lbg, np.zeros(count), np.array(span_lower, dtype=float)])
        self.ubg = np.concatenate([*ubg, np.zeros(count), np.array(span_upper, dtype=float)])
        self.lbw = np.concatenate([t.lbw for t in transcriptions])
        self.ubw = np.concatenate([t.ubw for t in transcriptions])
        self.variable_count, self.constraint_count = int(w.numel()), int(g.numel())
        scaling = None
        if all(t.scaling is not None for t in transcriptions):
            scaling = NlpScaling(
                scale=np.concatenate([t.scaling.scale for t in transcriptions]),
                shift=np.concatenate([t.scaling.shift for t in transcriptions]),
                row_scale=np.concatenate([*(t.scaling.row_scale for t in transcriptions),
                                          *link_scale]))
        self.policy = NlpPolicy({"x": w, "p": par, "f": f, "g": g}, self.lbw, self.ubw,
                                self.lbg, self.ubg, solver, scaling)
        self.meshes = tuple(t.mesh for t in transcriptions)

    @staticmethod
    def _stop_terms(j: int, a, b, pieces: list, x_minus, x_plus, lam_b, P, jump):
        """(c, s_x, s_p) of join j, where phase a ends at its stop (joins.py): u- the
        control at the end of phase a (its last Radau point, tf), u+ phase b's first
        segment's control polynomial at its start (no Radau point: what a replay holds
        before the join), t the join time."""
        nz = a.nz
        nodes_a, nodes_b = a.layout.node_count, b.layout.node_count
        m_a, m_b, C = a.problem.m, b.problem.m, a.layout.collocation_count
        u_minus = pieces[j][nz * nodes_a + m_a * (C - 1):nz * nodes_a + m_a * C]
        first = b.layout.points(0)
        U_b = cs.reshape(pieces[j + 1][b.nz * nodes_b:b.nz * nodes_b + m_b * first.stop],
                         m_b, first.stop)
        weights = b.layout.basis(0).control_at(np.zeros(1))[0]
        u_plus = cs.mtimes(U_b, cs.DM(weights))
        t_join = pieces[j][-2] if a.free_start else pieces[j][-1]
        c = stop_factor_function(a.problem, b.problem, jump)(
            x_minus, u_minus, x_plus, u_plus, lam_b, P, t_join)
        s_x, s_p = stop_gradients(a.problem)(x_minus, P, t_join)
        return c, s_x, s_p

    def initial_guess(self) -> np.ndarray:
        return np.concatenate([t.initial_guess() for t in self.transcriptions])

    def start_from(self, solution: PhasedSolution) -> np.ndarray:
        """A primal start from a solution on any meshes, phase by phase."""
        return np.concatenate([t.start_from(s) for t, s in
                               zip(self.transcriptions, solution.phases)])

    def solve(self, alpha: float, start: np.ndarray | None = None,
              warm: PhasedSolution | None = None) -> PhasedSolution:
        """Solve at alpha: warm-started from `warm` (on the same meshes), from the primal
        point `start`, or from the file's guesses."""
        par = self._parameters(alpha)
        if warm is not None and self._holds(warm):
            outcome = self.policy.solve(par, warm=warm.warm)
        else:
            outcome = self.policy.solve(par, start=self.initial_guess() if start is None
                                        else start)
        return self._solution(float(alpha), par, outcome)

    def barrier_gap(self, solution: PhasedSolution) -> float:
        """NlpPolicy.barrier_gap over every phase of a solution of this NLP (how far
        IPOPT's interior point leaves J from the NLP's optimum); 0 for one of other
        meshes."""
        if not self._holds(solution):
            return 0.0
        return self.policy.barrier_gap(solution.warm, self._parameters(solution.alpha))

    def tighten(self, solution: PhasedSolution, gap: float) -> PhasedSolution:
        """The solution again with IPOPT's duality gap over every phase driven to about
        `gap` (NlpPolicy.tighten, as one phase's is); `solution` itself where it is of
        other meshes or the tightening does not converge."""
        if not self._holds(solution):
            return solution
        par = self._parameters(solution.alpha)
        tightened = self._solution(solution.alpha, par,
                                   self.policy.tighten(solution.warm, par, None, gap))
        if tightened.status != "solved":
            return solution
        return replace(tightened, solve_s=tightened.solve_s + solution.solve_s,
                       iterations=tightened.iterations + solution.iterations)

    def _parameters(self, alpha: float) -> np.ndarray:
        """The NLP's parameters at alpha: [alpha, p0]."""
        return np.concatenate([[alpha], self.transcriptions[0].problem.p0])

    def _holds(self, solution: PhasedSolution) -> bool:
        """Whether the solution is a point of this NLP (solved on its meshes)."""
        return bool(solution.warm) and solution.warm.get("meshes") == self.meshes

    def _message(self, outcome: Outcome, par: np.ndarray, phases: list[Solution]) -> str:
        """For a solve that did not end `solved`: what IPOPT said (once, as the first
        phase's message says it) and the joined NLP's worst violation."""
        if outcome.status == "solved":
            return ""
        said = [part for part in phases[0].message.split("; ")
                if part and not part.startswith("largest violation")]
        worst = self.policy.worst_violation(outcome.w, par)
        if worst is not None:
            label, _ = self.labels[worst[0]]
            said.append(f"largest violation {worst[1]:.3g}: {label}")
        return "; ".join(said)

    def _solution(self, alpha: float, par: np.ndarray, outcome: Outcome) -> PhasedSolution:
        phases = []
        x = np.asarray(outcome.warm["x"]).ravel()
        lam_x = np.asarray(outcome.warm["lam_x"]).ravel()
        lam_g = np.asarray(outcome.warm["lam_g"]).ravel()
        for k, t in enumerate(self.transcriptions):
            a, b = self.offsets[k], self.offsets[k + 1]
            r0, r1 = self.rows[k], self.rows[k + 1]
            part = Outcome(w=outcome.w[a:b], status=outcome.status,
                           return_status=outcome.return_status,
                           iterations=outcome.iterations, solve_s=outcome.solve_s,
                           functions_s=outcome.functions_s,
                           warm={"x": cs.DM(x[a:b]), "lam_x": cs.DM(lam_x[a:b]),
                                 "lam_g": cs.DM(lam_g[r0:r1])})
            phases.append(t._solution(alpha, par, part))
        warm = dict(outcome.warm)
        warm["meshes"] = self.meshes
        message = self._message(outcome, par, phases)
        return PhasedSolution(
            alpha=alpha, status=outcome.status, phases=phases,
            J=sum(s.J for s in phases), J_s=sum(s.J_s for s in phases),
            sensitivity=sum(s.sensitivity for s in phases), iterations=outcome.iterations,
            solve_s=outcome.solve_s, return_status=outcome.return_status, message=message,
            warm=warm)

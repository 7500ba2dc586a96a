"""Result tables with the column names fixed by the format document.

The tables every command writes (sweep, trajectory) are plain `Table`s written with the
csv module, so `cdoc solve` never pays for importing pandas; the Monte-Carlo tables and
everything that is grouped or plotted are pandas DataFrames. Both are written the same
way: floats as %.15g, missing values empty.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._numerics.solution import Solution
from .._outputs.store import write_atomic
from .._replay.violations import limits
from .closedloop import ClosedLoopResult
from .montecarlo import MonteCarlo
from .study import Study

FLOAT_FORMAT = "%.15g"


@dataclass
class Table:
    """Named columns over rows: a list of row lists, or a 2-D numeric array."""

    columns: list[str]
    rows: list | np.ndarray

    def to_frame(self):
        import pandas as pd

        return pd.DataFrame(list(self.rows) if isinstance(self.rows, list) else self.rows,
                            columns=self.columns)

    def write(self, handle) -> None:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(self.columns)
        for row in self.rows:
            writer.writerow([_cell(value) for value in row])


def _cell(value):
    if isinstance(value, (float, np.floating)):
        return "" if math.isnan(value) else FLOAT_FORMAT % value
    return value


def sweep_frame(study: Study, solutions: list[Solution],
                refined: dict[float, Solution] | None = None) -> Table:
    """One row per alpha: alpha, status, J, J_s, sensitivity, mu0_<q>, solve_s, iterations,
    message, error_estimate (largest relative state error, accuracy.py), segments and
    nodes (collocation points) of the alpha's final mesh; with `refined` (the same alphas
    on a finer mesh) also J_mesh_error and mu0_mesh_error, the differences to it
    (absolute for J, largest relative for mu0)."""
    parameters = study.problem.parameters
    rows = []
    for solution in solutions:
        row: dict[str, Any] = {"alpha": solution.alpha, "status": solution.status, "J": solution.J,
               "J_s": solution.J_s, "sensitivity": solution.sensitivity, "tf": solution.tf}
        mu0 = solution.mu0
        row.update({f"mu0_{q}": float(mu0[i]) for i, q in enumerate(parameters)})
        row.update({"solve_s": solution.solve_s, "iterations": solution.iterations,
                    "message": solution.message, "error_estimate": solution.error_estimate,
                    "segments": solution.mesh.segments,
                    "nodes": solution.layout.control_count})
        judged = np.asarray(solution.mu0_error, dtype=float)
        row.update({f"mu0_error_{q}": float(judged[i]) if judged.size == len(parameters)
                    else math.nan for i, q in enumerate(parameters)})
        if refined is not None:
            errors, why = _mesh_errors(solution, refined.get(solution.alpha))
            row.update(errors)
            row["message"] = "; ".join(filter(None, [row["message"], why]))
        rows.append(row)
    free = ["tf"] if study.problem.free_time else []  # a column only where tf is free
    columns = ["alpha", "status", "J", "J_s", "sensitivity", *free,
               *[f"mu0_{q}" for q in parameters], "solve_s", "iterations", "message",
               "error_estimate", "segments", "nodes"]
    if refined is not None:
        columns += ["J_mesh_error", "mu0_mesh_error"]
    columns += [f"mu0_error_{q}" for q in parameters]
    return Table(columns, [[row[c] for c in columns] for row in rows])


def _mesh_errors(solution: Solution, finer: Solution | None) -> tuple[dict, str]:
    """Differences to the finer mesh, and why they are blank where either solve did not
    converge (for the row's message)."""
    if finer is None or not (solution.converged and finer.converged):
        why = ""
        if solution.converged:
            ended = "was not made" if finer is None else f"ended {finer.status}"
            why = f"mesh check blank: the solve on the finer mesh {ended}"
        return {"J_mesh_error": math.nan, "mu0_mesh_error": math.nan}, why
    relative = np.abs(solution.mu0 - finer.mu0) / np.maximum(np.abs(finer.mu0), 1e-300)
    return {"J_mesh_error": abs(solution.J - finer.J),
            "mu0_mesh_error": float(np.max(relative)) if relative.size else math.nan}, ""


def trajectory_frame(study: Study, solutions: list[Solution],
                     per_segment: int = 10) -> Table:
    """Long format on a fine grid through the collocation polynomials, solved alphas only:
    alpha, t, states, controls, the method's added states (lambda_<s>, mu_<q> for C-DOC),
    then `penalty`, the integrand of the sensitivity cost before alpha."""
    problem = study.problem
    columns = ["alpha", "t", *problem.states, *problem.controls,
               *study.augmented.costate_names, "penalty"]
    dynamics = study.augmented.dynamics_function()
    frames = []
    for solution in solutions:
        if not solution.converged:
            continue
        t = solution.mesh.fine_times(per_segment)  # each solution on its own grid
        P = np.tile(problem.p0[:, None], (1, t.size))
        z = solution.states_at(t)
        u = solution.controls_at(t)
        penalty = np.asarray(dynamics.map(t.size)(z, u, P, t[None, :])[2]).reshape(1, -1)
        data = np.vstack([np.full(t.size, solution.alpha), t, z[:problem.n], u,
                          z[problem.n:], penalty])
        frames.append(data.T)
    return Table(columns, np.vstack(frames) if frames else np.zeros((0, len(columns))))


def montecarlo_frame(study: Study, result: MonteCarlo, found: list | None = None):
    """One row per (alpha, sample): alpha, sample, <parameters>, J, <state>_final, status
    (`ok`, `nan_cost`, `diverged` or `no_stop`; J is empty where the draw did not replay);
    with a free final time also `tf`, where each draw's replay ended; then
    violation_<limit>, the draw's largest excess over each path constraint and terminal
    inequality (_replay/violations.py): of `found` (default: every one of the problem)."""
    import pandas as pd

    problem = study.problem
    found = limits(problem) if found is None else found
    samples = result.draws.shape[1]
    frames = []
    for alpha in result.alphas:
        data = {"alpha": np.full(samples, alpha), "sample": np.arange(samples)}
        data.update({q: result.draws[i] for i, q in enumerate(problem.parameters)})
        data["J"] = result.J[alpha]
        data.update({f"{s}_final": result.x_final[alpha][i] for i, s in enumerate(problem.states)})
        data["tf"] = result.t_final[alpha]
        data["status"] = result.status[alpha]
        data.update({f"violation_{name}": excess
                     for name, excess in result.violation.get(alpha, {}).items()})
        frames.append(pd.DataFrame(data))
    free = ["tf"] if problem.free_time else []  # each draw's stop time
    columns = ["alpha", "sample", *problem.parameters, "J", *[f"{s}_final" for s in problem.states],
               *free, "status", *[f"violation_{limit.name}" for limit in found]]
    if not frames:
        return pd.DataFrame(columns=columns)
    return pd.concat(frames, ignore_index=True)[columns]


def montecarlo_summary(study: Study, solutions: list, result: MonteCarlo,
                       found: list | None = None):
    """One row per alpha with the spread of J, and the first-order prediction from mu(t0).

    J_std_linear = sqrt(sum_q mu0_q^2 Var(p_q)) with the sample variance of the draws
    (ddof = 1, as J_std), so for a cost affine in p the two agree to integration accuracy.
    The statistics are over the draws that replayed (`draws_ok`); `draws_failed` counts
    the others (status `nan_cost`, `diverged` or `no_stop` in montecarlo.csv): J_mean,
    J_std, J_p95 are then conditional on replaying, while J_p50_all and J_p95_all count
    every draw, a censored one at +inf. With a free final time, tf_mean and tf_std are
    the spread of the draws' stop times, and the draws that never stopped are counted
    (draws_no_stop, no_stop_fraction). `law` is the law the replays applied (open, hold N,
    or a caller's law's key; J_std_linear, the solved control's first order, is empty for
    any but open). Last, per path constraint and terminal inequality, violated_<limit>,
    violation_max_<limit> and violated_predicted_<limit> (of `found`, default: every one).
    """
    import pandas as pd

    variance = _sample_variance(result.draws)
    found = limits(study.problem) if found is None else found
    rows = []
    for solution in solutions:
        row = {"alpha": solution.alpha, "samples": result.draws.shape[1],
               "J_nominal": solution.J}
        costs = result.J.get(solution.alpha)
        if costs is not None:
            costs = costs[np.isfinite(costs)]  # over the draws that replayed
            row.update(draws_ok=int(costs.size),
                       draws_failed=int(result.draws.shape[1] - costs.size))
        times = result.t_final.get(solution.alpha)
        if times is not None and np.isfinite(times).any():
            times = times[np.isfinite(times)]
            row.update(tf_mean=float(np.mean(times)),
                       tf_std=float(np.std(times, ddof=1)) if times.size > 1 else 0.0)
        status = result.status.get(solution.alpha)
        if status is not None:
            # draws that did not replay (never stopped, diverged, no cost) are censored,
            # not absent: the statistics above are over the others, these count every
            # draw, a censored one as +inf (worse than any that replayed)
            censored = status != "ok"
            every = np.where(censored, np.inf, result.J[solution.alpha])
            # a draw's value, not an interpolation (none between +inf and +inf)
            row.update(J_p50_all=_rank(every, 50), J_p95_all=_rank(every, 95))
            if study.problem.free_time:
                never = status == "no_stop"
                row.update(draws_no_stop=int(never.sum()), no_stop_fraction=float(never.mean()))
        if costs is not None and costs.size:
            row.update(J_mean=float(np.mean(costs)),
                       J_std=float(np.std(costs, ddof=1)) if costs.size > 1 else 0.0,
                       J_min=float(np.min(costs)), J_max=float(np.max(costs)),
                       J_p05=float(np.percentile(costs, 5)),
                       J_p95=float(np.percentile(costs, 95)))
        if costs is not None:
            mu0 = solution.mu0
            law = result.law.get(solution.alpha, "open")
            # mu(t0) is the first order of the solved control as it is: for another law
            # (a hold, a law of the caller's) it predicts nothing, and is left empty
            row["J_std_linear"] = float(np.sqrt(np.sum(mu0**2 * variance))) \
                if law == "open" else float("nan")
            row["J_replay_nominal"] = result.J_replay_nominal[solution.alpha]
            row["replay"] = result.replay.get(solution.alpha)
            row["law"] = law
        row["status"] = solution.status
        row.update(_violation_columns(result.violation.get(solution.alpha, {}), found))
        rows.append(row)
    columns = ["alpha", "samples", "J_nominal", "J_mean", "J_std", "J_min", "J_max", "J_p05",
               "J_p95", "J_std_linear", "J_replay_nominal", "replay", "law", "status",
               "draws_ok", "draws_failed"]
    if study.problem.free_time:
        columns += ["tf_mean", "tf_std", "draws_no_stop", "no_stop_fraction"]
    columns += ["J_p50_all", "J_p95_all"]
    for limit in found:
        columns += [f"violated_{limit.name}", f"violation_max_{limit.name}",
                    f"violated_predicted_{limit.name}"]
    return pd.DataFrame(rows, columns=columns)


def _violation_columns(violation: dict[str, np.ndarray], found: list) -> dict[str, float]:
    """violated_<name> (the share of the draws that replayed whose path or final state
    breaks the limit), violation_max_<name> (the largest excess) and
    violated_predicted_<name> (1 - Phi(k) for its margin k, 0.5 without one: the normal
    theory's share where the limit is ridden), per limit."""
    row = {}
    for limit in found:
        excess = violation.get(limit.name)
        replayed = excess[np.isfinite(excess)] if excess is not None else np.zeros(0)
        if replayed.size:
            row[f"violated_{limit.name}"] = float(np.mean(replayed > 0))
            row[f"violation_max_{limit.name}"] = float(np.max(replayed))
        row[f"violated_predicted_{limit.name}"] = limit.predicted
    return row


def closedloop_frame(study: Study, result: ClosedLoopResult, found: list | None = None):
    """One row per (alpha, sample), on the open loop's draws: alpha, sample, <parameters>,
    J, <state>_final, effort, track, miss_<state>, sat_time, status, violation_<limit>
    (docs/closed-loop.md; of `found`, default: every limit of the problem)."""
    import pandas as pd

    problem = study.problem
    found = limits(problem) if found is None else found
    samples = result.draws.shape[1]
    columns = ["alpha", "sample", *problem.parameters, "J",
               *[f"{s}_final" for s in problem.states], "effort", "track",
               *[f"miss_{s}" for s in problem.states], "sat_time", "status",
               *[f"violation_{limit.name}" for limit in found]]
    frames = []
    for alpha in result.alphas:
        one = result.per_alpha[alpha]
        data: dict[str, Any] = {"alpha": np.full(samples, alpha), "sample": np.arange(samples)}
        data.update({q: result.draws[i] for i, q in enumerate(problem.parameters)})
        data["J"] = one.J
        data.update({f"{s}_final": one.x_final[i] for i, s in enumerate(problem.states)})
        data.update(effort=one.effort, track=one.track)
        data.update({f"miss_{s}": one.miss[i] for i, s in enumerate(problem.states)})
        data.update(sat_time=one.sat_time, status=one.status)
        data.update({f"violation_{name}": excess for name, excess in one.violation.items()})
        frames.append(pd.DataFrame(data))
    if not frames:
        return pd.DataFrame(columns=columns)
    return pd.concat(frames, ignore_index=True)[columns]


def closedloop_summary(study: Study, solutions: list, result: ClosedLoopResult,
                       found: list | None = None):
    """One row per alpha: the closed-loop spread of J and its first-order prediction from
    the closed-loop mu(t0) (J_std_linear, as montecarlo_summary's), the mean feedback
    effort and tracking cost, the RMS terminal miss per state, the mean time outside the
    bounds and the draws that saturated at all, over the draws that replayed."""
    import pandas as pd

    problem = study.problem
    variance = _sample_variance(result.draws)
    columns = ["alpha", "samples", "J_nominal", "J_mean", "J_std", "J_std_linear",
               *[f"mu0_cl_{q}" for q in problem.parameters], "effort_mean", "track_mean",
               *[f"miss_rms_{s}" for s in problem.states], "sat_time_mean",
               "draws_saturated", "draws_ok", "draws_failed", "status", "message"]
    found = limits(problem) if found is None else found
    for limit in found:
        columns += [f"violated_{limit.name}", f"violation_max_{limit.name}",
                    f"violated_predicted_{limit.name}"]
    rows = []
    for solution in solutions:
        row: dict[str, Any] = {"alpha": solution.alpha, "samples": result.draws.shape[1],
                               "status": solution.status}
        one = result.per_alpha.get(solution.alpha)
        if one is not None:
            ok = one.status == "ok"
            J = one.J[ok]
            row.update(J_nominal=one.J_nominal, message=one.message,
                       draws_ok=int(ok.sum()), draws_failed=int((~ok).sum()),
                       J_std_linear=float(np.sqrt(np.sum(one.mu0**2 * variance))))
            row.update({f"mu0_cl_{q}": float(one.mu0[i])
                        for i, q in enumerate(problem.parameters)})
            row.update(_violation_columns(one.violation, found))
            if J.size:
                miss = one.miss[:, ok]
                row.update(J_mean=float(np.mean(J)),
                           J_std=float(np.std(J, ddof=1)) if J.size > 1 else 0.0,
                           effort_mean=float(np.mean(one.effort[ok])),
                           track_mean=float(np.mean(one.track[ok])),
                           sat_time_mean=float(np.mean(one.sat_time[ok])),
                           draws_saturated=int(np.sum(one.sat_time[ok] > 0)))
                row.update({f"miss_rms_{s}": float(np.sqrt(np.mean(miss[i] ** 2)))
                            for i, s in enumerate(problem.states)})
                clipped = problem.feedback is not None and problem.feedback.saturate
                if row["draws_saturated"] and clipped:
                    row["J_std_linear"] = float("nan")
                    row["message"] = "; ".join(filter(None, [row["message"], _saturated(
                        row["draws_saturated"], J.size, row["sat_time_mean"])]))
        rows.append(row)
    return pd.DataFrame(rows, columns=columns)


def _saturated(saturated: int, draws: int, mean_time: float) -> str:
    """Why a closed loop's J_std_linear is left empty: its first order is the unsaturated
    law's, which a law clipped at its bounds on some draws does not follow."""
    return (f"J_std_linear left empty: the law saturates on {saturated} of {draws} draws "
            f"({mean_time:.3g} time units outside its bounds on average), and its first "
            "order (mu0_cl) is the unsaturated law's")


def gains_frame(study: Study, result: ClosedLoopResult):
    """The law's gains: alpha, t, K_<control>_<state>, GAIN_POINTS times a segment with
    both ends, so each breakpoint has a row for either side."""
    import pandas as pd

    problem = study.problem
    names = [f"K_{c}_{s}" for c in problem.controls for s in problem.states]
    frames = []
    for alpha in result.alphas:
        one = result.per_alpha[alpha]
        T = one.gain_times.size
        data = np.column_stack([np.full(T, alpha), one.gain_times,
                                one.gains.reshape(T, len(names))])
        frames.append(pd.DataFrame(data, columns=["alpha", "t", *names]))
    if not frames:
        return pd.DataFrame(columns=["alpha", "t", *names])
    return pd.concat(frames, ignore_index=True)


def _sample_variance(draws: np.ndarray) -> np.ndarray:
    """Var p_q of the draws (l, S), ddof = 1 as J_std; 0 for a single draw."""
    return np.var(draws, axis=1, ddof=1) if draws.shape[1] > 1 else np.zeros(draws.shape[0])


def _rank(values: np.ndarray, percent: float) -> float:
    """The percentile of `values` as the draw at that rank (numpy's inverted_cdf)."""
    if not values.size:
        return float("nan")
    return float(np.percentile(values, percent, method="inverted_cdf"))


def write_csv(table, path: Path) -> None:
    """Write a Table or a DataFrame atomically, floats as %.15g."""
    if isinstance(table, Table):
        def writer(target: Path):
            with open(target, "w", newline="", encoding="utf-8") as handle:
                table.write(handle)
    else:
        def writer(target: Path):
            table.to_csv(target, index=False, float_format=FLOAT_FORMAT)
    write_atomic(path, writer)

"""`cdoc solve`, `sweep` and `montecarlo` of a multi-phase problem: the phased study's
results written to a claimed results folder (docs/phases.md, docs/outputs.md).

sweep.csv has a row per alpha with its join times and each phase's duration; trajectory.csv
a `phase` column; montecarlo.csv and montecarlo_summary.csv the single phase's columns
(tables.py), the draws replayed through every phase and jump, with the phase each censored
draw stopped in; the figures mark the joins on every plot against t.
"""

from __future__ import annotations

import platform
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from .._numerics.phased_nlp import PhasedSolution
from .._outputs.plots import plot_study
from .._outputs.store import ResultsFolder, claim_folder, run_key, write_text
from .._version import __version__
from ..progress import Reporter
from .montecarlo import ADAPTIVE, MonteCarlo, draw_parameters, failed_counts
from .phased import PhasedStudy
from .tables import montecarlo_frame, montecarlo_summary, write_csv

TRAJECTORY_POINTS = 10  # per segment of each phase's mesh


@dataclass
class PhasedOutcome:
    """What a phased run wrote and found."""

    folder: ResultsFolder
    solutions: list[PhasedSolution]
    written: list[Path] = field(default_factory=list)
    summary: pd.DataFrame | None = None
    failed_draws: dict = field(default_factory=dict)  # alpha -> {status: count}
    closed_summary: pd.DataFrame | None = None  # closedloop_summary.csv, with a closed loop
    closed_failed_draws: dict = field(default_factory=dict)  # as failed_draws, closed loop
    study: PhasedStudy | None = None
    sweep: pd.DataFrame | None = None  # sweep.csv
    replay: dict = field(default_factory=dict)  # alpha -> how its draws were replayed

    @property
    def failed(self) -> list[PhasedSolution]:
        """The alphas not solved (any status but `solved`)."""
        return [s for s in self.solutions if not s.solved]


def phased_key(study: PhasedStudy, command: str, with_montecarlo: bool) -> str:
    spec = study.spec
    return run_key({"phases": [phase.model_dump(mode="json") for phase in spec.phases],
                    "names": spec.phase_names, "links": [link.jump for link in spec.links],
                    "montecarlo": with_montecarlo, "cdoc": __version__})


def run_phased(study: PhasedStudy, out: Path | None, results_root: Path, command: str,
               with_montecarlo: bool, reporter: Reporter | None = None,
               force: bool = False, allow_other_files: bool = False,
               plots: bool = True) -> PhasedOutcome:
    """Solve every alpha of the phased problem (and replay the draws); write it all."""
    reporter = reporter or Reporter()
    spec = study.spec
    started = datetime.now(timezone.utc)
    out = out if out is not None else results_root / spec.name
    timings: dict[str, float] = {}
    folder = claim_folder(out, phased_key(study, command, with_montecarlo), None, force,
                          allow_other_files, reporter.note)
    with folder:
        _run_file(folder, study, command, started, timings, [], finished=False)
        clock = time.perf_counter()
        alphas = spec.alphas
        with reporter.progress(f"{spec.name}: solving {len(alphas)} alpha across "
                               f"{len(spec.phases)} phases", len(alphas)) as advance:
            study.on_refinement = reporter.note
            solutions = study.sweep(alphas, on_solution=lambda done: advance(1))
        timings["solve_s"] = time.perf_counter() - clock
        sweep = sweep_table(study, solutions)
        outcome = PhasedOutcome(folder=folder, solutions=solutions, study=study, sweep=sweep)
        trajectory = trajectory_table(study, solutions)
        for name, table in (("sweep.csv", sweep), ("trajectory.csv", trajectory)):
            write_csv(table, folder.path(name))
            outcome.written.append(folder.path(name))
        samples = None
        settings = spec.phases[-1].montecarlo  # the last phase's has the file's loop
        if with_montecarlo:
            draws = draw_parameters(spec.first, settings.samples, settings.seed)
        if with_montecarlo and settings.loop in ("open", "both"):
            clock = time.perf_counter()
            with reporter.progress(f"{spec.name}: Monte-Carlo, {draws.shape[1]} draws",
                                   len(solutions)) as advance:
                samples, outcome.summary = montecarlo_tables(study, solutions, draws,
                                                             advance)
            timings["montecarlo_s"] = time.perf_counter() - clock
            outcome.failed_draws = failed_counts(
                {float(alpha): group["status"].to_numpy()
                 for alpha, group in samples.groupby("alpha")})
            for name, table in (("montecarlo.csv", samples),
                                ("montecarlo_summary.csv", outcome.summary)):
                write_csv(table, folder.path(name))
                outcome.written.append(folder.path(name))
        if with_montecarlo and settings.loop in ("closed", "both"):
            clock = time.perf_counter()
            closed_loop_tables(study, outcome, draws, reporter, plots)
            timings["closedloop_s"] = time.perf_counter() - clock
        if plots:
            clock = time.perf_counter()
            first = study.problems[0]
            outcome.written += plot_study(
                folder.path, spec.first.display_title, first.states, first.controls,
                first.parameters, trajectory, samples, outcome.summary, joins=spec.joins)
            timings["plots_s"] = time.perf_counter() - clock
        _run_file(folder, study, command, started, timings, solutions, finished=True)
        outcome.written.append(folder.path("run.yaml"))
    return outcome


def closed_loop_tables(study: PhasedStudy, outcome: PhasedOutcome, draws: np.ndarray,
                       reporter: Reporter, plots: bool) -> None:
    """Each converged alpha's controls tracked by the feedback law through every phase
    on the open loop's draws (closed_loop_frames): the tables and their figures."""
    spec, folder = study.spec, outcome.folder
    with reporter.progress(f"{spec.name}: closed loop, {draws.shape[1]} draws across "
                           f"{len(spec.phases)} phases", len(outcome.solutions)) as advance:
        table, summary, gains, result = closed_loop_frames(study, outcome.solutions, draws,
                                                           advance)
    for alpha, one in result.per_alpha.items():
        if one.message:
            reporter.note(f"{spec.name}: alpha={alpha:g}: no closed loop: {one.message}")
    outcome.closed_summary = summary
    outcome.closed_failed_draws = result.failed_draws()
    for name, frame in (("closedloop.csv", table), ("closedloop_summary.csv", summary),
                        ("gains.csv", gains)):
        write_csv(frame, folder.path(name))
        outcome.written.append(folder.path(name))
    if plots:
        from .._outputs.plots import plot_closed_loop

        outcome.written += plot_closed_loop(folder.path, spec.first.display_title,
                                            outcome.summary, summary, gains,
                                            joins=spec.joins)


def closed_loop_frames(study: PhasedStudy, solutions: list[PhasedSolution],
                       draws: np.ndarray, advance=lambda n=1: None):
    """(closedloop.csv, closedloop_summary.csv, gains.csv, the ClosedLoopResult) in the
    single phase's columns (tables.py), with `failed_phase` per draw (the phase a draw
    that did not replay stopped in), `draws_failed_<phase>` per alpha and gains per
    phase. Limits are not counted across phases yet (no violation columns)."""
    from .phased_closedloop import gains_frame, phased_closed_loop
    from .tables import closedloop_frame, closedloop_summary

    names = study.spec.phase_names
    loop = phased_closed_loop(study, solutions, draws, advance)
    result = loop.result
    last = study.studies[-1]
    table = closedloop_frame(last, result, found=[])
    summary = closedloop_summary(last, solutions, result, found=[])
    _name_failed_phases(table, summary, names, loop.failed_phase, solutions)
    return table, summary, gains_frame(study, loop), result


def _name_failed_phases(table: pd.DataFrame, summary: pd.DataFrame, names: list[str],
                        where: dict[float, np.ndarray], solutions: list) -> None:
    """The table's `failed_phase` after its status (the phase each draw that did not
    replay stopped in, `where[alpha]` its index, -1 where it replayed) and the summary's
    `draws_failed_<phase>`; its rows in the order of `where`'s alphas."""
    alphas = list(where)
    table.insert(table.columns.get_loc("status") + 1, "failed_phase",
                 np.concatenate([np.array([names[k] if k >= 0 else "" for k in where[a]],
                                          dtype=object) for a in alphas])
                 if alphas else np.zeros(0, dtype=object))
    for k, name in enumerate(names):
        summary[f"draws_failed_{name}"] = [int(np.sum(where[s.alpha] == k))
                                           if s.alpha in where else np.nan for s in solutions]


def _run_file(folder: ResultsFolder, study: PhasedStudy, command: str, started: datetime,
              timings: dict, solutions: list[PhasedSolution], finished: bool) -> None:
    """run.yaml: what ran, on which meshes, and the versions."""
    record = {
        "key": folder.key, "command": command, "complete": finished,
        "phases": study.spec.phase_names, "joins": study.spec.joins,
        "started": started.isoformat(timespec="seconds"),
        "finished": datetime.now(timezone.utc).isoformat(timespec="seconds") if finished
        else None,
        "timings_s": {k: round(v, 4) for k, v in timings.items()},
        "meshes": {float(s.alpha): {name: phase.mesh.record() for name, phase in
                                    zip(study.spec.phase_names, s.phases)}
                   for s in solutions},
        "scheme": study.spec.first.transcription.method,
        "versions": {"cdoc": __version__, "python": platform.python_version()},
        "problem": {"phases": [phase.model_dump(mode="json") for phase in study.spec.phases],
                    "links": [link.jump for link in study.spec.links]},
    }
    write_text(folder.path("run.yaml"), yaml.safe_dump(record, sort_keys=False))


def sweep_table(study: PhasedStudy, solutions: list[PhasedSolution]) -> pd.DataFrame:
    """A row per alpha: status, J, J_s, the sensitivity, mu(t0), the joins, each phase's
    duration, the estimate, nodes, iterations, time and message."""
    names, parameters = study.spec.phase_names, study.parameters
    rows = []
    for s in solutions:
        row = {"alpha": s.alpha, "status": s.status, "J": s.J, "J_s": s.J_s,
               "sensitivity": s.sensitivity}
        row.update({f"mu0_{q}": float(v) for q, v in zip(parameters, s.mu0)})
        row.update({f"mu0_error_{q}": (float(s.mu0_error[i]) if s.mu0_error.size else
                                       np.nan) for i, q in enumerate(parameters)})
        row.update({f"t_{a}_{b}": phase.tf for a, b, phase in
                    zip(names[:-1], names[1:], s.phases[:-1])})
        row["tf"] = s.tf
        row.update({f"duration_{name}": phase.tf - phase.mesh.t0
                    for name, phase in zip(names, s.phases)})
        row.update({"error_estimate": s.error_estimate,
                    "nodes": sum(p.layout.control_count for p in s.phases),
                    "iterations": s.iterations, "solve_s": s.solve_s,
                    "message": s.message})
        rows.append(row)
    return pd.DataFrame(rows)


def trajectory_table(study: PhasedStudy, solutions: list[PhasedSolution]) -> pd.DataFrame:
    """Each converged alpha's states, controls and co-states, phase by phase, on a grid
    of TRAJECTORY_POINTS a segment (both ends of every phase)."""
    first = study.problems[0]
    names = study.studies[0].names
    frames = []
    for s in solutions:
        if not s.converged:
            continue
        for name, phase in zip(study.spec.phase_names, s.phases):
            t = phase.mesh.fine_times(TRAJECTORY_POINTS)
            frame = pd.DataFrame({"alpha": s.alpha, "phase": name, "t": t})
            z = phase.states_at(t)
            for i, column in enumerate(names):
                frame[column] = z[i]
            u = phase.control(t, right_closed=False)
            u[:, -1] = phase.control(t[-1:], right_closed=True)[:, 0]
            for i, control in enumerate(first.controls):
                frame[control] = u[i]
            frames.append(frame)
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def montecarlo_tables(study: PhasedStudy, solutions: list[PhasedSolution],
                      draws: np.ndarray, advance=lambda n=1: None
                      ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(montecarlo.csv, montecarlo_summary.csv) in the single phase's columns: each
    converged alpha's controls replayed through every phase and jump on the draws. A draw
    that stops replaying is censored as one phase would censor it, and `failed_phase`
    (the table) and `draws_failed_<phase>` (the summary) say in which phase it stopped.
    Limits are not counted across phases yet (no violation columns)."""
    names = study.spec.phase_names
    J, x_final, status, t_final, nominal, where, joins = {}, {}, {}, {}, {}, {}, {}
    for s in solutions:
        if s.converged:
            flights = study.replay_draws(s, draws)
            J[s.alpha], x_final[s.alpha], status[s.alpha] = \
                flights.J, flights.x_final, flights.status
            t_final[s.alpha] = flights.t_final
            nominal[s.alpha] = float(study.replay(s, study.p0[:, None])[0][0])
            where[s.alpha] = flights.failed_phase
            joins[s.alpha] = flights.joins
        advance(1)
    alphas = list(J)
    result = MonteCarlo(draws=draws, alphas=alphas, J=J, x_final=x_final,
                        J_replay_nominal=nominal, replay={a: ADAPTIVE for a in alphas},
                        status=status, t_final=t_final, law={a: "open" for a in alphas})
    last = study.studies[-1]
    samples = montecarlo_frame(last, result, found=[])
    summary = montecarlo_summary(last, solutions, result, found=[])
    _name_failed_phases(samples, summary, names, where, solutions)
    events = [j for j, problem in enumerate(study.problems[:-1]) if problem.stop is not None]
    for j in events:  # each draw stages at its own event: when
        samples.insert(samples.columns.get_loc("status"), f"t_{names[j]}_{names[j + 1]}",
                       np.concatenate([joins[a][j] for a in alphas]) if alphas else
                       np.zeros(0))
    return samples, summary

"""Whole runs as the commands perform them: claim the results folder, solve, replay, write
tables, figures and `run.yaml`. A sweep is its steps in order (`solve_alphas`,
`check_mesh`, `write_sweep_tables`, `replay_draws`, `draw_figures`); compare, frontier,
check and batch are built on it. Nothing here prints: progress and notes go through a
`Reporter` that the command line supplies."""

from __future__ import annotations

import platform
import signal
import threading
import time
from collections.abc import Callable
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .._model.schemes import SCHEMES
from .._model.spec import ProblemSpec, method_variant
from .._numerics.solution import Solution
from .._outputs.figures import Figures, Under
from .._outputs.store import (
    REPORT_FILE,
    RUN_FILE,
    ResultsFolder,
    claim_folder,
    folder_key,
    run_key,
    solution_key,
    write_text,
)
from .._version import __version__
from ..progress import Reporter
from .montecarlo import MonteCarlo, draw_parameters, montecarlo
from .study import Study


@dataclass
class RunOptions:
    out: Path | None = None
    jobs: int = 1
    force: bool = False
    plots: bool = True
    results_root: Path = Path("results")
    scheduler: str | None = None  # a dask.distributed scheduler address (--backend dask)
    mesh_check: bool = False  # also solve on a finer mesh and report the differences
    allow_other_files: bool = False  # write into a folder that holds files cdoc did not write


@dataclass
class Outcome:
    """What a run produced, for the command line to summarise."""

    study: Study
    folder: ResultsFolder
    solutions: list[Solution]
    written: list[Path] = field(default_factory=list)
    sweep: Any = None  # the sweep table (tables.Table)
    replay: dict = field(default_factory=dict)  # alpha -> how its draws were replayed
    summary: Any = None  # Monte-Carlo summary frame (a DataFrame), when there is one
    finals: dict = field(default_factory=dict)  # alpha -> final states of the draws (n, S)
    timings: dict = field(default_factory=dict)
    failed_draws: dict = field(default_factory=dict)  # alpha -> {nan: k, diverged: k}
    closed_summary: Any = None  # closedloop_summary.csv (a DataFrame), with a closed loop
    closed_failed_draws: dict = field(default_factory=dict)  # as failed_draws, closed loop

    @property
    def failed(self) -> list[Solution]:
        return [s for s in self.solutions if not s.solved]


def run_sweep(spec: ProblemSpec, options: RunOptions, reporter: Reporter | None = None,
              command: str = "sweep", with_montecarlo: bool = False,
              source: str | None = None, study: Study | None = None,
              then: Callable[[Outcome], None] | None = None,
              finish_later: ExitStack | None = None) -> Outcome:
    """Solve every alpha of the resolved problem (and replay it when asked); write all.

    The results folder is locked for the whole run; `then(outcome)` runs inside it, before
    the final run.yaml (cdoc check writes its table there). The figures are drawn in
    worker processes meanwhile (outputs.figures) and written before that run.yaml. With
    `finish_later` (a batch's) the run returns before that: the stack's close writes its
    figures and its run.yaml and unlocks its folder, so its figures are drawn while the
    next problem is solved."""
    reporter = reporter or Reporter()
    started = datetime.now(timezone.utc)
    timings = {}
    clock = time.perf_counter()
    study = study if study is not None else Study(spec, source)
    timings["build_s"] = time.perf_counter() - clock
    for note in study.notes:
        reporter.note(f"{spec.name}: {note}")
    out = options.out if options.out is not None else options.results_root / spec.name
    with ExitStack() as own:
        stack = own if finish_later is None else finish_later
        folder = stack.enter_context(_claim(out, folder_key(spec), options, reporter,
                                            solution_key(spec)))
        figures = Figures(parallel=options.plots)
        outcome = _sweep_steps(folder, study, options, reporter, command, with_montecarlo,
                               started, timings, figures)
        if then is not None:
            then(outcome)

        def finish() -> None:  # once the figures are written, the run is complete
            clock = time.perf_counter()
            outcome.written += figures.wait()
            timings["plots_s"] = timings.get("plots_s", 0.0) + time.perf_counter() - clock
            write_run_file(folder, spec, command, options, started, timings, finished=True,
                           solutions=outcome.solutions, replay=outcome.replay)
            outcome.written.append(folder.path(RUN_FILE))

        stack.callback(finish)
    return outcome


def _claim(root: Path, key: str, options: RunOptions, reporter: Reporter,
           solution: str | None = None) -> ResultsFolder:
    return claim_folder(root, key, solution, options.force, options.allow_other_files,
                        reporter.note)


def _sweep_steps(folder: ResultsFolder, study: Study, options: RunOptions, reporter: Reporter,
                 command: str, with_montecarlo: bool, started: datetime,
                 timings: dict, figures: Figures) -> Outcome:
    """The body of run_sweep, in a claimed folder: its steps in order."""
    write_run_file(folder, study.spec, command, options, started, timings, finished=False)
    clock = time.perf_counter()
    solutions = solve_alphas(study, folder, reporter)
    timings["solve_s"] = time.perf_counter() - clock
    refined = check_mesh(study, solutions, reporter) if options.mesh_check else None
    outcome = Outcome(study=study, folder=folder, solutions=solutions, timings=timings)
    trajectory = write_sweep_tables(outcome, refined)
    samples = draws = None
    loop = study.spec.montecarlo.loop
    if with_montecarlo and loop in ("open", "both"):
        clock = time.perf_counter()
        samples, draws = replay_draws(outcome, options, reporter)
        timings["montecarlo_s"] = time.perf_counter() - clock
    if with_montecarlo and loop in ("closed", "both"):
        clock = time.perf_counter()
        replay_closed_loop(outcome, options, reporter, figures)
        timings["closedloop_s"] = time.perf_counter() - clock
    if options.plots:
        clock = time.perf_counter()
        draw_figures(outcome, trajectory, samples, draws, figures)
        timings["plots_s"] = time.perf_counter() - clock  # and the wait, when finished
    return outcome


def solve_alphas(study: Study, folder: ResultsFolder, reporter: Reporter) -> list[Solution]:
    """The continuation over the file's alphas, cached in the folder; sweep.csv rewritten
    after every alpha so a killed sweep keeps its rows."""
    from .tables import sweep_frame, write_csv

    spec = study.spec
    alphas = sorted(set(spec.alphas))
    with reporter.progress(f"{spec.name}: solving {len(alphas)} alpha", len(alphas)) as advance, \
            _interrupt_between_solves() as interrupted:
        def solved_one(done: list[Solution]) -> None:
            write_csv(sweep_frame(study, done), folder.path("sweep.csv"))
            advance(1)
            if interrupted():
                raise KeyboardInterrupt

        study.on_refinement = lambda text: reporter.note(f"{spec.name}: {text}")
        try:
            solutions = study.sweep(alphas, cache=folder, on_solution=solved_one)
        finally:
            study.on_refinement = None
    reused = [s.alpha for s in solutions if s.from_cache]
    if reused:
        reporter.note(f"{spec.name}: reused {len(reused)} cached alpha, solved "
                      f"{len(solutions) - len(reused)} (--force recomputes)")
    return solutions


def check_mesh(study: Study, solutions: list[Solution], reporter: Reporter
               ) -> dict[float, Solution]:
    """Each converged alpha solved again on its scheme's check mesh of its own final mesh
    (degree + 2 for Radau; started from it, not refined), for J_mesh_error and
    mu0_mesh_error."""
    converged = [s for s in solutions if s.converged]
    refined = {}
    with reporter.progress(f"{study.spec.name}: mesh check, degree + 2",
                           len(converged)) as advance:
        for solution in converged:
            mesh = study.reference(study.transcription.check_mesh(solution.mesh))
            finer = study.transcription_on(mesh).solve(solution.alpha, warm=solution)
            finer = replace(finer, mu0=study.sensitivity_of_cost(finer))
            refined[solution.alpha] = finer
            advance(1)
    return refined


def write_sweep_tables(outcome: Outcome, refined: dict[float, Solution] | None):
    """sweep.csv and trajectory.csv; returns the trajectory table (for the figures)."""
    from .tables import sweep_frame, trajectory_frame, write_csv

    study, folder = outcome.study, outcome.folder
    sweep = sweep_frame(study, outcome.solutions, refined)
    outcome.sweep = sweep  # a Table: pandas only where a frame is needed (report.md)
    write_csv(sweep, folder.path("sweep.csv"))
    trajectory = trajectory_frame(study, outcome.solutions)
    write_csv(trajectory, folder.path("trajectory.csv"))
    outcome.written += [folder.path("sweep.csv"), folder.path("trajectory.csv")]
    return trajectory


def replay_draws(outcome: Outcome, options: RunOptions, reporter: Reporter):
    """Each solved control on the file's draws: montecarlo.csv and its summary. Returns
    (the samples table, the draws)."""
    from .._replay.compiled import cache_folder
    from .tables import montecarlo_frame, montecarlo_summary, write_csv

    study, folder, solutions = outcome.study, outcome.folder, outcome.solutions
    spec = study.spec
    mc = spec.montecarlo
    draws = draw_parameters(spec, mc.samples, mc.seed)
    solved = [s for s in solutions if s.converged]
    total = len(solved) * (mc.samples + 1)
    with reporter.progress(f"{spec.name}: Monte-Carlo, {mc.samples} draws x "
                           f"{len(solved)} alpha", total) as advance:
        result: MonteCarlo = montecarlo(study, solutions, draws, options.jobs, advance,
                                        options.scheduler, str(cache_folder()))
    for note in result.notes:
        reporter.note(f"{spec.name}: the Monte-Carlo replay is not compiled: {note}")
    samples = montecarlo_frame(study, result)
    outcome.finals = result.x_final
    outcome.replay = result.replay
    outcome.failed_draws = result.failed_draws()
    outcome.summary = montecarlo_summary(study, solutions, result)
    write_csv(samples, folder.path("montecarlo.csv"))
    write_csv(outcome.summary, folder.path("montecarlo_summary.csv"))
    outcome.written += [folder.path("montecarlo.csv"), folder.path("montecarlo_summary.csv")]
    return samples, draws


def replay_closed_loop(outcome: Outcome, options: RunOptions, reporter: Reporter,
                       figures: Figures) -> None:
    """Each solved control tracked by its feedback law on the file's draws (the open
    loop's): closedloop.csv, closedloop_summary.csv, gains.csv and their figures."""
    from .closedloop import closed_loop
    from .tables import closedloop_frame, closedloop_summary, gains_frame, write_csv

    study, folder, solutions = outcome.study, outcome.folder, outcome.solutions
    spec = study.spec
    mc = spec.montecarlo
    draws = draw_parameters(spec, mc.samples, mc.seed)
    solved = [s for s in solutions if s.converged]
    with reporter.progress(f"{spec.name}: closed loop, {mc.samples} draws x "
                           f"{len(solved)} alpha", len(solved) * (mc.samples + 1)) as advance:
        result = closed_loop(study, solutions, draws, options.jobs, advance, options.scheduler)
    for alpha, one in result.per_alpha.items():
        if one.message:
            reporter.note(f"{spec.name}: alpha={alpha:g}: no closed loop: {one.message}")
    outcome.closed_summary = closedloop_summary(study, solutions, result)
    outcome.closed_failed_draws = result.failed_draws()
    tables = {"closedloop.csv": closedloop_frame(study, result),
              "closedloop_summary.csv": outcome.closed_summary,
              "gains.csv": gains_frame(study, result)}
    for name, table in tables.items():
        write_csv(table, folder.path(name))
        outcome.written.append(folder.path(name))
    if options.plots:
        from .._outputs.plots import plot_closed_loop

        figures.draw(plot_closed_loop, Under(folder.folder), study.problem.title,
                     outcome.summary, outcome.closed_summary, tables["gains.csv"])


def draw_figures(outcome: Outcome, trajectory, samples, draws, figures: Figures) -> None:
    """The study's figures (and montecarlo_trajectories.png when there were draws), handed
    to `figures`."""
    from .._outputs.plots import plot_study

    study, folder = outcome.study, outcome.folder
    problem = study.problem
    frame = trajectory.to_frame()
    figures.draw(plot_study, Under(folder.folder), problem.title, problem.states,
                 problem.controls, problem.parameters, frame, samples, outcome.summary)
    if draws is not None and outcome.finals:
        _plot_draws(study, outcome.solutions, draws, frame, folder, figures)


def _plot_draws(study: Study, solutions: list[Solution], draws, trajectory,
                folder: ResultsFolder, figures: Figures, count: int = 25) -> None:
    """montecarlo_trajectories.png: the first `count` draws replayed on a fine grid, the
    replays made in the figure worker too (draw_paths)."""
    runs = [(s.alpha, s.control, s.x0) for s in solutions if s.converged]
    figures.draw(draw_paths, study.spec, runs, draws[:, :count],
                 folder.path("montecarlo_trajectories.png"), trajectory)
    if any(c.lower != c.upper for c in study.problem.path_constraints) and runs:
        figures.draw(draw_limits, study.spec, runs, draws[:, :count],
                     folder.path("limits.png"), trajectory)


def draw_limits(spec: ProblemSpec, runs: list, draws: np.ndarray, path: Path,
                trajectory) -> Path:
    """limits.png: each path constraint's g along the draws' replays, the nominal path's
    and its margin band g +- k sigma_g (docs/robust-constraints.md); a figure worker's
    task, as draw_paths."""
    from .._model.margins import sigma_along
    from .._numerics.control_law import OpenLoop
    from .._outputs.plots import plot_limits
    from .._replay.simulate import Replayer
    from .._replay.violations import ViolationCheck
    from .montecarlo import _problem

    problem = _problem(spec)
    replayer = Replayer(problem, rtol=1e-8, atol=1e-10)  # for the eye
    panels: dict[str, dict] = {c.name: {"label": c.label, "margin": c.margin,
                                        "upper": c.upper, "lower": c.lower, "alphas": {}}
                               for c in problem.path_constraints if c.lower != c.upper}
    for alpha, control, x0 in runs:
        law = OpenLoop(control)
        check = ViolationCheck(problem, replayer, law, x0)
        try:
            t, x = replayer.trajectories(law, draws, x_start=x0)
        except FloatingPointError:
            t, x = _trajectories_each(replayer, law, x0, draws)
        draws_g = check.path_values(t, x, draws[:, :x.shape[1]])
        frame = trajectory[trajectory["alpha"] == alpha]
        nominal = check.path_values(frame["t"].to_numpy(),
                                    frame[list(problem.states)].to_numpy().T[:, None, :],
                                    problem.p0.reshape(-1, 1))
        for constraint in problem.path_constraints:
            if constraint.name not in panels:  # an equality: no limit to plot
                continue
            panels[constraint.name]["alphas"][alpha] = {
                "t": t, "draws": draws_g[constraint.name], "t_nominal": frame["t"].to_numpy(),
                "nominal": nominal[constraint.name][0],
                "sigma": sigma_along(problem, constraint, frame)}
    return plot_limits(path, problem.title, panels)


def draw_paths(spec: ProblemSpec, runs: list, draws: np.ndarray, path: Path,
               trajectory) -> Path:
    """Replay each (alpha, control, x0) of `runs` on `draws` at the eye's accuracy and draw
    the paths (plots.plot_montecarlo_trajectories); a figure worker's task, so the problem
    is built from its spec, once per worker."""
    from .._outputs.plots import plot_montecarlo_trajectories
    from .._replay.simulate import Replayer
    from .montecarlo import _problem

    problem = _problem(spec)
    replayer = Replayer(problem, rtol=1e-8, atol=1e-10)  # for the eye
    paths = {}
    for alpha, control, x0 in runs:
        try:
            paths[alpha] = replayer.trajectories(control, draws, x_start=x0)
        except FloatingPointError:  # a draw that blows up: drawn one by one, or left out
            paths[alpha] = _trajectories_each(replayer, control, x0, draws)
    return plot_montecarlo_trajectories(path, problem.title, problem.states, paths,
                                        trajectory)


def _trajectories_each(replayer, control, x0, draws):
    """Replayed paths of the draws that replay; the others are left out of the figure."""
    kept, t = [], replayer.grid(control)
    for j in range(draws.shape[1]):
        try:
            t_j, x = replayer.trajectories(control, draws[:, j:j + 1], x_start=x0)
            kept.append(x)
            t = t_j if t_j.size > t.size else t  # past tf, each draw runs to its own stop
        except FloatingPointError:
            pass
    n = len(x0)
    padded = [np.concatenate([x, np.full((n, 1, t.size - x.shape[2]), np.nan)], axis=2)
              for x in kept]
    return t, np.concatenate(padded, axis=1) if padded else np.zeros((n, 0, t.size))


@contextmanager
def _interrupt_between_solves():
    """Defer Ctrl-C to the end of the solve in flight (a second one stops at once).

    CasADi turns a KeyboardInterrupt raised inside IPOPT into a warning and carries on,
    so the default handler cannot stop a sweep; a flag checked between solves can.
    """
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield lambda: False
        return
    requested = []

    def handler(signum, frame):
        if requested:
            raise KeyboardInterrupt
        requested.append(signum)

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield lambda: bool(requested)
    finally:
        signal.signal(signal.SIGINT, previous)


def write_run_file(folder: ResultsFolder, spec: ProblemSpec, command: str,
                   options: RunOptions, started: datetime, timings: dict,
                   finished: bool, solutions: list[Solution] | None = None,
                   replay: dict | None = None) -> None:
    """run.yaml: everything needed to reproduce the results beside it."""
    from .._replay.compiled import cache_folder, compiler

    replays = {float(alpha): how for alpha, how in (replay or {}).items()}

    record = {
        "key": folder.key,
        "solution_key": folder.solution_key,
        "command": command,
        "complete": finished,
        "options": {"jobs": options.jobs, "force": options.force, "plots": options.plots,
                    "scheduler": options.scheduler, "mesh_check": options.mesh_check},
        "started": started.isoformat(timespec="seconds"),
        "finished": datetime.now(timezone.utc).isoformat(timespec="seconds") if finished
        else None,
        "timings_s": {k: round(v, 4) for k, v in timings.items()},
        "alphas_solved": [s.alpha for s in solutions or [] if not s.from_cache],
        "alphas_reused": [s.alpha for s in solutions or [] if s.from_cache],
        "meshes": {float(s.alpha): s.mesh.record() for s in solutions or []},
        "scheme": {"name": spec.transcription.method,
                   "title": SCHEMES[spec.transcription.method].title},
        "levers": speed_levers(spec),
        "compile": {"setting": spec.solver.compile, "compiler": compiler(),
                    "cache": str(cache_folder()), "replays": replays},
        "versions": {"cdoc": __version__, "python": platform.python_version(),
                     **{package: installed(package) for package in
                        ("casadi", "numpy", "scipy", "pandas", "pydantic", "joblib")}},
        "problem": spec.model_dump(mode="json"),
    }
    write_text(folder.path(RUN_FILE), _dump(record))


def speed_levers(spec: ProblemSpec) -> dict:
    """The speed settings a solve chose (issue 25): MUMPS's ordering by NLP size (unless
    solver.ipopt names one) and the mesh sequencing of a first solve."""
    from .._numerics.nlp_policy import QAMD_ORDER, QAMD_VARIABLES
    from .._numerics.sequencing import SEQUENCE_FACTOR, SEQUENCE_FROM

    order = spec.solver.ipopt.get("mumps_pivot_order")
    return {"mumps_pivot_order": {"solver.ipopt": order} if order is not None else
            {"from_variables": QAMD_VARIABLES, "order": QAMD_ORDER, "below": "automatic"},
            "mesh_sequencing": {"from_segments": SEQUENCE_FROM, "coarser_by": SEQUENCE_FACTOR}}


def _dump(record: dict) -> str:
    """run.yaml's text: libyaml's emitter where PyYAML has it (the same text, 4x faster)."""
    return yaml.dump(record, Dumper=getattr(yaml, "CSafeDumper", yaml.SafeDumper),
                     sort_keys=False)


@cache
def installed(package: str) -> str:
    """A package's version, read from its metadata (importing pandas to ask would cost
    0.2 s), once a process."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(package)
    except PackageNotFoundError:
        return "not installed"


def compare_rows(outcome: Outcome) -> list[dict]:
    """compare.csv rows of one method's study (state count taken from the built problem)."""
    study, summary = outcome.study, outcome.summary
    closed = outcome.closed_summary
    rows = []
    for solution in outcome.solutions:
        spread = summary[summary["alpha"] == solution.alpha].iloc[0] if summary is not None \
            else {"J_std": float("nan"), "J_min": float("nan"), "J_max": float("nan")}
        row = {"method": study.spec.desensitize.method, "alpha": solution.alpha,
               "states": study.augmented.state_count,
               "nlp_variables": study.transcription.variable_count,
               "solve_s": solution.solve_s, "iterations": solution.iterations,
               "J": solution.J, "J_std": spread["J_std"], "J_min": spread["J_min"],
               "J_max": spread["J_max"]}
        finals = outcome.finals.get(solution.alpha)
        for i, state in enumerate(study.problem.states):
            values = finals[i][np.isfinite(finals[i])] if finals is not None else np.zeros(0)
            row[f"{state}_final_std"] = (float(np.std(values, ddof=1)) if values.size > 1
                                         else float("nan"))
        row["status"] = solution.status
        if closed is not None:  # after the open loop's columns: the same draws tracked
            tracked = closed[closed["alpha"] == solution.alpha].iloc[0]
            row.update(J_std_closed=tracked["J_std"], effort_mean=tracked["effort_mean"],
                       track_mean=tracked["track_mean"])
        rows.append(row)
    return rows


def run_batch(studies: list[Study], options: RunOptions, reporter: Reporter | None = None,
              on_problem: Callable[[Outcome], object] | None = None,
              title: str = "cdoc batch") -> list[Outcome]:
    """Every problem of a run configuration, built (its guess checked) before anything is
    written: sweep, Monte-Carlo and figures, each in <out>/<name>/, and batch_summary.csv
    and report.md in <out>."""
    import pandas as pd

    from .._outputs.report import batch_report
    from .phased import PhasedStudy
    from .phased_runs import phased_key, run_phased
    from .tables import write_csv

    reporter = reporter or Reporter()
    specs = [study.spec for study in studies]
    root = Path(options.out if options.out is not None else options.results_root)
    key = run_key({"batch": [phased_key(study, "batch", True) if isinstance(study, PhasedStudy)
                             else folder_key(study.spec) for study in studies]})
    started = datetime.now(timezone.utc)
    outcomes = []
    with _claim(root, key, options, reporter) as folder:
        with ExitStack() as finishing:  # each problem's figures drawn during the next
            for spec, study in zip(specs, studies):
                problem_options = RunOptions(out=root / spec.name, jobs=options.jobs,
                                             force=options.force, plots=options.plots,
                                             scheduler=options.scheduler,
                                             allow_other_files=options.allow_other_files)
                if isinstance(study, PhasedStudy):  # docs/phases.md: its own run
                    outcome = run_phased(study, root / spec.name, options.results_root,
                                         "batch", True, reporter, force=options.force,
                                         allow_other_files=options.allow_other_files,
                                         plots=options.plots)
                else:
                    outcome = run_sweep(spec, problem_options, reporter, command="batch",
                                        with_montecarlo=True, source=study.source,
                                        study=study, finish_later=finishing)
                if on_problem is not None:
                    on_problem(outcome)
                outcomes.append(outcome)
        frames = []
        for outcome in outcomes:
            # the open loop's Monte-Carlo summary; a problem run with `loop: closed` alone
            # gives its closed loop's
            summary = outcome.summary if outcome.summary is not None else \
                outcome.closed_summary
            if summary is None:
                continue
            frame = summary.copy()
            frame.insert(0, "problem", outcome.study.spec.name)
            frames.append(frame)
        write_csv(pd.concat(frames, ignore_index=True) if frames else
                  pd.DataFrame(columns=["problem"]), folder.path("batch_summary.csv"))
        write_text(folder.path(REPORT_FILE), batch_report(outcomes, root, title))
        record = {"key": key, "command": "batch", "complete": True,
                  "started": started.isoformat(timespec="seconds"),
                  "problems": [spec.name for spec in specs]}
        write_text(folder.path(RUN_FILE), _dump(record))
    return outcomes


def run_compare(spec: ProblemSpec, methods: list[str], options: RunOptions,
                reporter: Reporter, source: str) -> tuple[object, list[Outcome], Path]:
    """Each method's sweep and Monte-Carlo on the same draws, in <root>/<method>/;
    compare.csv and compare.png in <root>. Returns (table, outcomes, root)."""
    import pandas as pd

    from .._outputs.plots import plot_compare
    from .tables import write_csv

    variants = [method_variant(spec, method) for method in methods]
    root = options.out if options.out is not None else \
        options.results_root / spec.name / "compare"
    key = run_key({"compare": [folder_key(v) for v in variants]})
    started = datetime.now(timezone.utc)
    rows, outcomes = [], []
    with _claim(root, key, options, reporter) as folder:
        for variant in variants:
            method_options = RunOptions(out=Path(root) / variant.desensitize.method,
                                        jobs=options.jobs, force=options.force,
                                        scheduler=options.scheduler,
                                        allow_other_files=options.allow_other_files)
            outcome = run_sweep(variant, method_options, reporter, command="compare",
                                with_montecarlo=True, source=source)
            rows += compare_rows(outcome)
            outcomes.append(outcome)
        frame = pd.DataFrame(rows)
        write_csv(frame, folder.path("compare.csv"))
        plot_compare(folder.path("compare.png"), spec.display_title, frame)
        write_run_file(folder, spec, "compare", options, started, {}, finished=True)
    return frame, outcomes, Path(root)


def run_frontier(spec: ProblemSpec, bound: str, points: int, options: RunOptions,
                 reporter: Reporter, source: str, study: Study | None = None):
    """The alpha sweep, then Problem 1 (bound = "sensitivity") or 2 ("cost") over bounds
    spanning it; frontier.csv, sweep.csv, frontier.png. Returns (table, points, root)."""
    import pandas as pd

    from .._outputs.plots import plot_frontier
    from .frontier import bounds_from_sweep, solve_frontier
    from .tables import sweep_frame, write_csv

    study = study if study is not None else Study(spec, source)
    root = options.out if options.out is not None else \
        options.results_root / spec.name / "frontier"
    key = run_key({"frontier": folder_key(spec), "bound": bound, "points": points})
    started = datetime.now(timezone.utc)
    alphas = sorted(set(spec.alphas))
    with _claim(root, key, options, reporter, solution_key(spec)) as folder:
        with reporter.progress(f"{spec.name}: alpha sweep", len(alphas)) as advance:
            solutions = study.sweep(alphas, cache=folder, on_solution=lambda done: advance(1))
        bounds = bounds_from_sweep(solutions, points, bound)
        front = []
        if bounds.size:
            with reporter.progress(f"{spec.name}: frontier, {len(bounds)} bounds",
                                   len(bounds)) as advance:
                front = solve_frontier(study, solutions, bounds, bound, advance)
        name = "D" if bound == "sensitivity" else "J_bar"
        frame = pd.DataFrame({name: [p.bound for p in front], "J": [p.J for p in front],
                              "J_c": [p.J_c for p in front],
                              "status": [p.status for p in front]})
        sweep_table = sweep_frame(study, solutions)
        write_csv(frame, folder.path("frontier.csv"))
        write_csv(sweep_table, folder.path("sweep.csv"))
        plot_frontier(folder.path("frontier.png"), spec.display_title, frame,
                      sweep_table.to_frame(), bound)
        write_run_file(folder, spec, "frontier", options, started, {}, finished=True,
                       solutions=solutions)
    return frame, front, Path(root)


def run_check(spec: ProblemSpec, times: int, tol: float, options: RunOptions,
              reporter: Reporter, source: str, study: Study | None = None):
    """The sweep, then Theorem 1 at `times` times for every solved alpha; check.csv.
    Returns (table, sweep outcome)."""
    from .tables import write_csv
    from .verify import check_table

    tables = []

    def check(outcome: Outcome) -> None:
        solved = [s for s in outcome.solutions if s.converged]
        with reporter.progress(f"{spec.name}: checking co-states", len(solved)) as advance:
            frame = check_table(outcome.study, solved, times, tol, advance)
        write_csv(frame, outcome.folder.path("check.csv"))
        outcome.written.append(outcome.folder.path("check.csv"))
        tables.append(frame)

    outcome = run_sweep(spec, options, reporter, command="check", source=source, study=study,
                        then=check)
    return tables[0], outcome

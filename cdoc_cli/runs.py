"""Whole runs as the commands perform them: resolve options, claim the results folder,
solve, replay, write tables, figures and `run.yaml`. Nothing here prints: progress and
notes go through a `Reporter` that the command line supplies."""

from __future__ import annotations

import platform
import signal
import threading
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import yaml
from pydantic import ValidationError

from . import __version__
from .errors import InputError
from .spec import ProblemSpec, check_semantics, error_message, first_error
from .store import RUN_FILE, ResultsFolder, run_key, write_text
from .study import Study, draw_parameters, montecarlo
from .transcribe import Solution


class Reporter:
    """Receives progress and notes; the default one is silent."""

    @contextmanager
    def progress(self, description: str, total: int):
        yield lambda advance=1: None

    def note(self, message: str) -> None:
        pass


@dataclass
class Overrides:
    """Command-line changes to the problem file; None keeps the file's value."""

    alpha: list[float] | None = None
    segments: int | None = None
    degree: int | None = None
    samples: int | None = None
    seed: int | None = None

    def changes(self) -> dict:
        return {key: value for key, value in self.__dict__.items() if value is not None}


_OVERRIDE_PATHS = {
    "alpha": ("desensitize", "alpha"), "segments": ("transcription", "segments"),
    "degree": ("transcription", "degree"), "samples": ("montecarlo", "samples"),
    "seed": ("montecarlo", "seed"),
}


def resolve(spec: ProblemSpec, overrides: Overrides, source: str,
            blame: Callable[[str], tuple[str, str]] | None = None) -> ProblemSpec:
    """The problem with the overrides applied and validated again. An override that is
    refused is reported where `blame(key)` says it came from: (file, YAML path), by
    default the command line's --<key>."""
    blame = blame or (lambda key: ("command line", f"--{key}"))
    data = spec.model_dump(mode="python")
    changes = overrides.changes()
    for key, value in changes.items():
        section, name = _OVERRIDE_PATHS[key]
        data[section][name] = value
    try:
        resolved = ProblemSpec.model_validate(data)
    except ValidationError as error:
        first = first_error(error)
        location = tuple(first["loc"])
        key = next((key for key, path in _OVERRIDE_PATHS.items()
                    if location[:2] == path and key in changes), None)
        where = blame(key) if key else (source, ".".join(map(str, location)))
        raise InputError(*where, error_message(first)) from None
    check_semantics(resolved, source)
    return resolved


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
    summary: object = None  # Monte-Carlo summary frame, when there is one
    finals: dict = field(default_factory=dict)  # alpha -> final states of the draws (n, S)
    timings: dict = field(default_factory=dict)
    failed_draws: dict = field(default_factory=dict)  # alpha -> {nan: k, diverged: k}

    @property
    def failed(self) -> list[Solution]:
        return [s for s in self.solutions if not s.solved]


def finer_mesh(spec: ProblemSpec) -> ProblemSpec:
    """The problem on the mesh a mesh check compares with: degree + 2 (at most 60), or
    twice the segments where the degree is at its limit."""
    data = spec.model_dump(mode="python")
    mesh = data["transcription"]
    if mesh["degree"] + 2 <= 60:
        mesh["degree"] += 2
    else:
        mesh["segments"] *= 2
    return ProblemSpec.model_validate(data)


def solution_key(spec: ProblemSpec) -> str:
    """What a cached solution depends on: all but title, Monte-Carlo and the name."""
    data = spec.model_dump(mode="json", exclude={"title", "montecarlo", "name"})
    return run_key({"problem": data, "cdoc": __version__})


def folder_key(spec: ProblemSpec) -> str:
    return run_key({"problem": spec.model_dump(mode="json"), "cdoc": __version__})


def run_sweep(spec: ProblemSpec, options: RunOptions, reporter: Reporter | None = None,
              command: str = "sweep", with_montecarlo: bool = False,
              source: str | None = None, study: Study | None = None,
              then: Callable[[Outcome], None] | None = None) -> Outcome:
    """Solve every alpha of the resolved problem (and replay it when asked); write all.

    The results folder is locked for the whole run; `then(outcome)` runs inside it, before
    the final run.yaml (cdoc check writes its table there)."""
    reporter = reporter or Reporter()
    started = datetime.now(timezone.utc)
    timings = {}
    clock = time.perf_counter()
    study = study if study is not None else Study(spec, source)
    timings["build_s"] = time.perf_counter() - clock
    out = options.out if options.out is not None else options.results_root / spec.name
    with claim_folder(out, folder_key(spec), options, reporter, solution_key(spec)) as folder:
        outcome = _sweep_into(folder, study, options, reporter, command, with_montecarlo,
                              started, timings)
        if then is not None:
            then(outcome)
        write_run_file(folder, spec, command, options, started, timings, finished=True,
                       solutions=outcome.solutions)
        outcome.written.append(folder.path(RUN_FILE))
    return outcome


def _sweep_into(folder: ResultsFolder, study: Study, options: RunOptions, reporter: Reporter,
                command: str, with_montecarlo: bool, started: datetime,
                timings: dict) -> Outcome:
    """The body of run_sweep, in a claimed folder: solve, replay, tables, figures."""
    from .tables import (
        montecarlo_frame,
        montecarlo_summary,
        sweep_frame,
        trajectory_frame,
        write_csv,
    )

    spec = study.spec
    write_run_file(folder, spec, command, options, started, timings, finished=False)

    clock = time.perf_counter()
    solutions: list[Solution] = []
    alphas = sorted(set(spec.alphas))
    with reporter.progress(f"{spec.name}: solving {len(alphas)} alpha", len(alphas)) as advance, \
            _interrupt_between_solves() as interrupted:
        def solved_one(done: list[Solution]) -> None:
            # Rewrite the table after every alpha: a killed sweep keeps its rows.
            write_csv(sweep_frame(study, done), folder.path("sweep.csv"))
            advance(1)
            if interrupted():
                raise KeyboardInterrupt

        solutions = study.sweep(alphas, cache=folder, on_solution=solved_one)
    timings["solve_s"] = time.perf_counter() - clock
    refined, refined_study = None, None
    if options.mesh_check:
        refined_study = Study(finer_mesh(spec), study.source)
        with reporter.progress(f"{spec.name}: mesh check, degree "
                               f"{refined_study.spec.transcription.degree}",
                               len(alphas)) as advance:
            finer = refined_study.sweep(alphas, on_solution=lambda done: advance(1))
        refined = {s.alpha: s for s in finer}
    outcome = Outcome(study=study, folder=folder, solutions=solutions, timings=timings)
    reused = [s.alpha for s in solutions if s.from_cache]
    if reused:
        reporter.note(f"{spec.name}: reused {len(reused)} cached alpha, solved "
                      f"{len(solutions) - len(reused)} (--force recomputes)")
    write_csv(sweep_frame(study, solutions, refined, refined_study), folder.path("sweep.csv"))
    trajectory = trajectory_frame(study, solutions)
    write_csv(trajectory, folder.path("trajectory.csv"))
    outcome.written += [folder.path("sweep.csv"), folder.path("trajectory.csv")]

    samples_frame = None
    if with_montecarlo:
        clock = time.perf_counter()
        mc = spec.montecarlo
        draws = draw_parameters(spec, mc.samples, mc.seed)
        solved = [s for s in solutions if s.solved]
        total = len(solved) * (mc.samples + 1)
        with reporter.progress(f"{spec.name}: Monte-Carlo, {mc.samples} draws x "
                               f"{len(solved)} alpha", total) as advance:
            result = montecarlo(study, solutions, draws, options.jobs, advance,
                                options.scheduler)
        samples_frame = montecarlo_frame(study, result)
        outcome.finals = result.x_final
        outcome.failed_draws = result.failed_draws()
        outcome.summary = montecarlo_summary(study, solutions, result)
        write_csv(samples_frame, folder.path("montecarlo.csv"))
        write_csv(outcome.summary, folder.path("montecarlo_summary.csv"))
        outcome.written += [folder.path("montecarlo.csv"), folder.path("montecarlo_summary.csv")]
        timings["montecarlo_s"] = time.perf_counter() - clock

    if options.plots:
        clock = time.perf_counter()
        from .plots import plot_study

        m = study.model
        frame = trajectory.to_frame()
        outcome.written += plot_study(folder.path, spec.display_title, m.states, m.controls,
                                      m.parameters, frame, samples_frame, outcome.summary)
        if with_montecarlo and outcome.finals:
            outcome.written.append(_plot_draws(study, solutions, draws, frame, folder))
        timings["plots_s"] = time.perf_counter() - clock
    return outcome


def _plot_draws(study: Study, solutions: list[Solution], draws, trajectory,
                folder: ResultsFolder, count: int = 25) -> Path:
    """montecarlo_trajectories.png: the first `count` draws replayed on a fine grid."""
    from .plots import plot_montecarlo_trajectories
    from .simulate import Replayer

    replayer = Replayer(study.model, study.mesh, rtol=1e-8, atol=1e-10)  # for the eye
    paths, t = {}, None
    for solution in solutions:
        if solution.solved:
            try:
                t, x = replayer.trajectories(solution.U, draws[:, :count],
                                             x_start=study.initial_state(solution))
            except FloatingPointError:  # a draw that blows up: drawn one by one, or left out
                t, x = _trajectories_each(replayer, solution.U, draws[:, :count],
                                          study.initial_state(solution))
            paths[solution.alpha] = x
    return plot_montecarlo_trajectories(folder.path("montecarlo_trajectories.png"),
                                        study.spec.display_title, study.model.states, t,
                                        paths, trajectory)


def _trajectories_each(replayer, U, draws, x0):
    """Replayed paths of the draws that replay; the others are left out of the figure."""
    t, kept = None, []
    for j in range(draws.shape[1]):
        try:
            t, x = replayer.trajectories(U, draws[:, j:j + 1], x_start=x0)
            kept.append(x)
        except FloatingPointError:
            pass
    if not kept:
        t, x = replayer.trajectories(U, draws[:, :0], x_start=x0)
        return t, x
    return t, np.concatenate(kept, axis=1)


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
                   finished: bool, solutions: list[Solution] | None = None) -> None:
    """run.yaml: everything needed to reproduce the results beside it."""
    from importlib.metadata import PackageNotFoundError, version

    def installed(package: str) -> str:
        try:  # read from the package metadata: importing pandas here would cost 0.2 s
            return version(package)
        except PackageNotFoundError:
            return "not installed"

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
        "versions": {"cdoc": __version__, "python": platform.python_version(),
                     **{package: installed(package) for package in
                        ("casadi", "numpy", "scipy", "pandas", "pydantic", "joblib")}},
        "problem": spec.model_dump(mode="json"),
    }
    write_text(folder.path(RUN_FILE), yaml.safe_dump(record, sort_keys=False))


def method_variant(spec: ProblemSpec, method: str) -> ProblemSpec:
    """The problem with another desensitization method; keys of other methods dropped."""
    data = spec.model_dump(mode="python")
    desensitize = data["desensitize"]
    desensitize["method"] = method
    if method == "costate":
        desensitize["state_weights"] = None
    if method != "sensitivity-matrix":
        desensitize["perturbation_weights"] = {}
    if method != "sensitivity-function":
        desensitize["final_only"] = False
    return ProblemSpec.model_validate(data)


def compare_rows(outcome: Outcome) -> list[dict]:
    """compare.csv rows of one method's study (state count taken from the built problem)."""
    study, summary = outcome.study, outcome.summary
    rows = []
    for solution in outcome.solutions:
        spread = summary[summary["alpha"] == solution.alpha].iloc[0]
        row = {"method": study.spec.desensitize.method, "alpha": solution.alpha,
               "states": study.augmented.state_count,
               "nlp_variables": study.transcription.variable_count,
               "solve_s": solution.solve_s, "iterations": solution.iterations,
               "J": solution.J, "J_std": spread["J_std"], "J_min": spread["J_min"],
               "J_max": spread["J_max"]}
        finals = outcome.finals.get(solution.alpha)
        for i, state in enumerate(study.model.states):
            row[f"{state}_final_std"] = (float(np.std(finals[i], ddof=1))
                                         if finals is not None and finals.shape[1] > 1
                                         else float("nan"))
        row["status"] = solution.status
        rows.append(row)
    return rows


def claim_folder(root: Path, key: str, options: RunOptions, reporter: Reporter,
                 solution_key: str | None = None) -> ResultsFolder:
    """Claim (and lock) an output folder for `key`, saying where another run's files went;
    with `solution_key`, the folder also caches solved alphas."""
    folder = ResultsFolder(Path(root), key, solution_key, options.force,
                           options.allow_other_files, reporter.note).claim()
    if folder.archived_to is not None:
        reporter.note(f"earlier results of another run moved to {folder.archived_to}")
    return folder


def run_batch(specs: list[tuple[ProblemSpec, str]], options: RunOptions,
              reporter: Reporter | None = None,
              on_problem: Callable[[Outcome], object] | None = None) -> list[Outcome]:
    """Every problem of a run configuration: sweep, Monte-Carlo and figures, each in
    <out>/<name>/, and batch_summary.csv in <out>. Every problem is built and its guess
    checked before anything is written."""
    import pandas as pd

    from .tables import write_csv

    reporter = reporter or Reporter()
    studies = [Study(spec, source) for spec, source in specs]
    root = Path(options.out if options.out is not None else options.results_root)
    key = run_key({"batch": [folder_key(spec) for spec, _ in specs]})
    started = datetime.now(timezone.utc)
    outcomes = []
    with claim_folder(root, key, options, reporter) as folder:
        for (spec, source), study in zip(specs, studies):
            problem_options = RunOptions(out=root / spec.name, jobs=options.jobs,
                                         force=options.force, plots=options.plots,
                                         scheduler=options.scheduler,
                                         allow_other_files=options.allow_other_files)
            outcome = run_sweep(spec, problem_options, reporter, command="batch",
                                with_montecarlo=True, source=source, study=study)
            if on_problem is not None:
                on_problem(outcome)
            outcomes.append(outcome)
        frames = []
        for outcome in outcomes:
            frame = outcome.summary.copy()
            frame.insert(0, "problem", outcome.study.spec.name)
            frames.append(frame)
        write_csv(pd.concat(frames, ignore_index=True), folder.path("batch_summary.csv"))
        record = {"key": key, "command": "batch", "complete": True,
                  "started": started.isoformat(timespec="seconds"),
                  "problems": [spec.name for spec, _ in specs]}
        write_text(folder.path(RUN_FILE), yaml.safe_dump(record, sort_keys=False))
    return outcomes


def run_compare(spec: ProblemSpec, methods: list[str], options: RunOptions,
                reporter: Reporter, source: str) -> tuple[object, list[Outcome], Path]:
    """Each method's sweep and Monte-Carlo on the same draws, in <root>/<method>/;
    compare.csv and compare.png in <root>. Returns (table, outcomes, root)."""
    import pandas as pd

    from .plots import plot_compare
    from .tables import write_csv

    variants = [method_variant(spec, method) for method in methods]
    root = options.out if options.out is not None else \
        options.results_root / spec.name / "compare"
    key = run_key({"compare": [folder_key(v) for v in variants]})
    started = datetime.now(timezone.utc)
    rows, outcomes = [], []
    with claim_folder(root, key, options, reporter) as folder:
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
                 reporter: Reporter, source: str):
    """The alpha sweep, then Problem 1 (bound = "sensitivity") or 2 ("cost") over bounds
    spanning it; frontier.csv, sweep.csv, frontier.png. Returns (table, points, root)."""
    import pandas as pd

    from .frontier import bounds_from_sweep, solve_frontier
    from .plots import plot_frontier
    from .tables import sweep_frame, write_csv

    study = Study(spec, source)
    root = options.out if options.out is not None else \
        options.results_root / spec.name / "frontier"
    key = run_key({"frontier": folder_key(spec), "bound": bound, "points": points})
    started = datetime.now(timezone.utc)
    alphas = sorted(set(spec.alphas))
    with claim_folder(root, key, options, reporter, solution_key(spec)) as folder:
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
              reporter: Reporter, source: str):
    """The sweep, then Theorem 1 at `times` times for every solved alpha; check.csv.
    Returns (table, sweep outcome)."""
    import pandas as pd

    from .tables import write_csv
    from .verify import check_costates, check_times

    tables = []

    def check(outcome: Outcome) -> None:
        study = outcome.study
        rows = []
        solved = [s for s in outcome.solutions if s.solved]
        with reporter.progress(f"{spec.name}: checking co-states", len(solved)) as advance:
            for solution in solved:
                rows += check_costates(study, solution, check_times(study, times))
                advance(1)
        columns = ["alpha", "t", "name", "costate", "finite_difference", "rel_error",
                   "costate_name"]
        frame = pd.DataFrame(rows, columns=columns)
        frame["passed"] = frame["rel_error"] <= tol  # NaN (a failed replay) does not pass
        write_csv(frame, outcome.folder.path("check.csv"))
        outcome.written.append(outcome.folder.path("check.csv"))
        tables.append(frame)

    outcome = run_sweep(spec, options, reporter, command="check", source=source, then=check)
    return tables[0], outcome

"""The `cdoc` command line: each command loads, calls the library, writes, and says where.

Bad input of any kind ends in one line on stderr naming the file (or option) and the
YAML path, with exit code 2 and nothing written. Failed solves are recorded and end in
exit code 1 after the rest of the study has run.
"""

from __future__ import annotations

import math
import os
import sys
from contextlib import contextmanager
from pathlib import Path

import typer

from . import __version__
from .errors import InputError, printable
from .lifetime import finishing, stop_on_sigterm, terminated
from .progress import Reporter

app = typer.Typer(add_completion=True, no_args_is_help=True, rich_markup_mode=None,
                  pretty_exceptions_enable=False,
                  help="Co-state desensitized optimal control (C-DOC): solve, sweep alpha, "
                       "Monte-Carlo, batch studies.")

ProblemArg = typer.Argument(..., help="Problem file (YAML, format 1).", show_default=False)
OutOpt = typer.Option(None, "--out", help="Output folder [default: results/<name>].")
SegmentsOpt = typer.Option(None, "--segments", help="Mesh intervals (overrides the file).")
DegreeOpt = typer.Option(None, "--degree", help="Collocation points per interval.")
JobsOpt = typer.Option(1, "--jobs", help="Parallel workers for Monte-Carlo replays.")
ForceOpt = typer.Option(False, "--force", help="Recompute instead of reusing cached solves.")
RtolOpt = typer.Option(1e-6, "--rtol", help="Relative tolerance of a number.")
AtolOpt = typer.Option(1e-12, "--atol", help="Absolute tolerance of a number.")
MaxSecondsOpt = typer.Option(None, "--max-seconds", help="Wall-clock budget of one alpha "
                             "[default: the file's, or 900].", show_default=False)
MaxNodesOpt = typer.Option(None, "--max-nodes", help="Collocation points a refined mesh "
                           "may reach [default: the file's, or 20000].", show_default=False)
ToleranceOpt = typer.Option(None, "--tolerance", help="Relative accuracy the mesh is refined "
                            "to [default: the file's transcription.tolerance, 1e-6].")
RefineOpt = typer.Option(None, "--refine/--no-refine", help="Refine the mesh until the "
                         "error estimate meets the tolerance [default: the file's, on].",
                         show_default=False)
MeshCheckOpt = typer.Option(False, "--mesh-check", help="Also solve with degree + 2 and "
                            "report J_mesh_error, mu0_mesh_error: the digits the mesh gives.")
OversubscribeOpt = typer.Option(False, "--oversubscribe", help="Start all --jobs workers even "
                                "when there are more than cores.")
AllowOpt = typer.Option(False, "--allow-other-files", help="Write into an --out folder that "
                        "holds files cdoc did not write (they are never moved or deleted).")
BackendOpt = typer.Option("loky", "--backend", help="Where Monte-Carlo replays run: loky "
                          "(local processes) or dask (a dask.distributed cluster).")
SchedulerOpt = typer.Option(None, "--scheduler", help="Dask scheduler address, e.g. "
                            "tcp://10.0.0.5:8786 (with --backend dask).")


def _fail(message: str, code: int = 2):
    typer.echo(printable(f"cdoc: {message}"), err=True)
    raise typer.Exit(code)


def _version(value: bool):
    if value:
        typer.echo(f"cdoc {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="Print the version and exit.")):
    """cdoc: batch studies of co-state desensitized optimal control."""


class _RichReporter(Reporter):
    """Progress bars on stderr (rich) at a terminal, one line per finished step in a log;
    notes as plain lines. rich is imported only when it draws."""

    def __init__(self):
        self._tables = None

    @property
    def tables(self):
        """Tables are results: stdout, wide enough for full numbers even in a log file."""
        if self._tables is None:
            from rich.console import Console

            self._tables = Console(width=None if sys.stdout.isatty() else 160)
        return self._tables

    @contextmanager
    def progress(self, description: str, total: int):
        if not sys.stderr.isatty():
            yield from self._logged(description, total)
            return
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
        )

        columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                   TimeElapsedColumn())
        with Progress(*columns, console=Console(stderr=True), transient=False) as bar:
            task = bar.add_task(description, total=total)
            yield lambda advance=1: bar.advance(task, advance)

    LOG_EVERY = 30.0  # seconds between the lines of a long step in a log

    @classmethod
    def _logged(cls, description: str, total: int):
        """The bar as lines: done/total and the elapsed time every LOG_EVERY seconds while
        the step runs (from a timer, so a single long solve shows too), and once at its
        end."""
        import threading
        import time

        done, start, finished = [0], time.perf_counter(), threading.Event()

        def line() -> None:
            typer.echo(f"{description}: {done[0]}/{total} in "
                       f"{time.perf_counter() - start:.1f} s", err=True)

        def tick() -> None:
            while not finished.wait(cls.LOG_EVERY):
                line()

        def advance(units=1):
            done[0] += units

        ticker = threading.Thread(target=tick, name="cdoc-progress", daemon=True)
        ticker.start()
        try:
            yield advance
        finally:
            finished.set()
            ticker.join()
            line()

    def note(self, message: str) -> None:
        typer.echo(printable(message), err=True)


def _alphas(text: str | None) -> list[float] | None:
    if text is None:
        return None
    values = []
    for part in text.split(","):
        try:
            value = float(part)
        except ValueError:
            raise InputError("command line", "--alpha",
                             f"expected numbers separated by commas, got {part.strip()!r}") \
                from None
        if not math.isfinite(value):
            raise InputError("command line", "--alpha", "alpha must be finite")
        values.append(value)
    return values


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _tolerance(value: float | None) -> float | None:
    if value is not None and not (math.isfinite(value) and 1e-12 <= value <= 0.1):
        raise InputError("command line", "--tolerance", f"must be between 1e-12 and 0.1, got "
                         f"{value}")
    return value


def _check_jobs(jobs: int, reporter=None, oversubscribe: bool = False) -> int:
    """The number of workers: 1..256, and no more than the cores here unless asked."""
    if not 1 <= jobs <= 256:
        raise InputError("command line", "--jobs", f"must be between 1 and 256, got {jobs}")
    cores = _cores()
    if jobs > cores and not oversubscribe:
        if reporter is not None:
            reporter.note(f"--jobs {jobs} is more than the {cores} core(s) here: using {cores} "
                          "(--oversubscribe to start them all)")
        return cores
    return jobs


def _load(problem: Path, phases: bool = False, **overrides):
    """The problem file with the command line's overrides (cdoc_cli.load); a multi-phase
    file only for the commands that take one (`phases`)."""
    from .api import PhasedProblem, load

    loaded = load(problem, **overrides)
    if isinstance(loaded, PhasedProblem) and not phases:
        raise InputError(str(problem), "phases", "this command does not take multi-phase "
                         "problems yet (cdoc show, solve, sweep, montecarlo and batch do)")
    return loaded


def _phased(loaded) -> bool:
    from .api import PhasedProblem

    return isinstance(loaded, PhasedProblem)


def _run_phased(loaded, out, command: str, montecarlo: bool, force: bool, plots: bool,
                allow_other_files: bool) -> None:
    """solve / sweep / montecarlo of a multi-phase problem: run, print, finish."""
    reporter = _RichReporter()
    outcome = loaded.run(out, montecarlo=montecarlo, command=command, progress=reporter,
                         force=force, plots=plots, allow_other_files=allow_other_files)
    _print_phased_sweep(loaded, outcome.solutions, reporter.tables)
    if outcome.summary is not None:
        _print_summary(outcome.summary, ["alpha", "samples", "draws_ok", "J_nominal",
                                         "J_mean", "J_std", "J_std_linear", "J_min", "J_max"],
                       "Monte-Carlo", reporter.tables)
    if outcome.closed_summary is not None:
        _print_closed_loop(outcome.closed_summary, reporter.tables)
    reporter.note(f"wrote {len(outcome.written)} files to {outcome.folder.folder}/")
    failed = [s for s in outcome.solutions if not s.solved]
    for s in failed:
        reporter.note(f"alpha={s.alpha:g} {s.status}: {s.message}")
    if failed:
        listing = ", ".join(f"alpha={s.alpha:g}: {s.status}" for s in failed)
        _fail(f"{len(failed)} of {len(outcome.solutions)} alpha not solved ({listing})", 1)
    _finish_draws([(loaded.name, outcome)])
    if outcome.failed_draws:
        listing = "; ".join(f"alpha={a:g}: {kinds['failed']} failed"
                            for a, kinds in outcome.failed_draws.items())
        _fail(f"some Monte-Carlo draws did not replay (status in montecarlo.csv): "
              f"{listing}", 1)


def _options(jobs=1, force=False, plots=True, backend="loky", scheduler=None,
             mesh_check=False, allow_other_files=False, reporter=None,
             oversubscribe=False) -> dict:
    """The run options of the API's runs (cdoc_cli.RUN_OPTIONS), checked."""
    return {"jobs": _check_jobs(jobs, reporter, oversubscribe), "force": force,
            "plots": plots, "scheduler": _scheduler(backend, scheduler),
            "mesh_check": mesh_check, "allow_other_files": allow_other_files}


def _scheduler(backend: str, scheduler: str | None) -> str | None:
    """The dask scheduler to use, or None for local workers; refuses what cannot work."""
    if backend == "loky":
        if scheduler is not None:
            raise InputError("command line", "--scheduler", "only used with --backend dask")
        return None
    if backend != "dask":
        raise InputError("command line", "--backend", f"expected loky or dask, got {backend!r}")
    if not scheduler:
        raise InputError("command line", "--scheduler", "--backend dask needs the address "
                         "of a dask.distributed scheduler, e.g. tcp://host:8786")
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise InputError("command line", "--backend", "dask.distributed is not installed: "
                         "pip install 'cdoc-cli[dask]'") from None
    from .api import reach_scheduler

    refused = reach_scheduler(scheduler)
    if refused:
        raise InputError("command line", "--scheduler", refused)
    return scheduler


def _finish(run, reporter) -> None:
    """Say where the results are; exit 1 when any alpha failed or any draw did not replay."""
    reporter.note(f"wrote {len(run.written)} files to {run.folder}/")
    failed = run.failed
    for solution in failed:
        if solution.message:
            reporter.note(f"alpha={solution.alpha:g} {solution.status}: {solution.message}")
    if failed:
        listing = ", ".join(f"alpha={s.alpha:g}: {s.status}" for s in failed)
        _fail(f"{len(failed)} of {len(run.solutions)} alpha not solved ({listing})", 1)
    _finish_draws([(run.problem.name, run)])


def _finish_draws(runs) -> None:
    """Exit 1 when a Monte-Carlo draw did not replay (the others are written and counted):
    `runs` are (problem name, outcome) pairs."""
    listing = [f"{name} alpha={alpha:g}{loop}: "
               + ", ".join(f"{count} {kind}" for kind, count in kinds.items())
               for name, run in runs for loop, failed in (("", run.failed_draws), (
                   " closed loop", getattr(run, "closed_failed_draws", {})))
               for alpha, kinds in failed.items()]
    if listing:
        _fail("some Monte-Carlo draws did not replay (status in montecarlo.csv; statistics "
              f"over the others): {'; '.join(listing)}", 1)


def _print_run(run, console) -> None:
    """A batch problem's sweep and Monte-Carlo tables, as it finishes."""
    _print_sweep(run, console)
    if run.summary is not None:
        _print_montecarlo(run.summary, console)
    if getattr(run, "closed_summary", None) is not None:
        _print_closed_loop(run.closed_summary, console)


def _print_phased_sweep(loaded, solutions, console) -> None:
    """A multi-phase problem's sweep: per alpha, its joins and nodes over all phases."""
    from rich.table import Table

    names = loaded.phase_names
    table = Table(title=f"{loaded.name}: sweep ({len(names)} phases)", title_justify="left")
    columns = ["alpha", "status", "J", "J_s", *[f"mu0_{q}" for q in loaded.parameters],
               *[f"t_{a}_{b}" for a, b in zip(names[:-1], names[1:])], "tf",
               "error_estimate", "nodes", "iterations", "solve_s"]
    for column in columns:
        table.add_column(column, justify="right")
    for s in solutions:
        table.add_row(f"{s.alpha:g}", s.status, f"{s.J:.8g}", f"{s.J_s:.8g}",
                      *[f"{v:.6g}" for v in s.mu0], *[f"{t:.6g}" for t in s.joins],
                      f"{s.tf:.6g}", f"{s.error_estimate:.1e}",
                      str(sum(p.layout.control_count for p in s.phases)), str(s.iterations),
                      f"{s.solve_s:.3f}")
    console.print(table)


def _print_sweep(run, console) -> None:
    from rich.table import Table

    if _phased(run.problem):
        _print_phased_sweep(run.problem, run.solutions, console)
        return
    problem = run.problem
    table = Table(title=f"{problem.name}: sweep", title_justify="left")
    parameters = problem.parameters
    free = problem.free_time
    for column in ["alpha", "status", "J", "J_s", "sensitivity", *(["tf"] if free else []),
                   *[f"mu0_{q}" for q in parameters], "error_estimate", "nodes", "iterations",
                   "solve_s"]:
        table.add_column(column, justify="right")
    for solution in run.solutions:
        mu0 = solution.mu0
        table.add_row(f"{solution.alpha:g}", solution.status, f"{solution.J:.8g}",
                      f"{solution.J_s:.8g}", f"{solution.sensitivity:.4g}",
                      *([f"{solution.tf:.8g}"] if free else []),
                      *[f"{v:.6g}" for v in mu0], f"{solution.error_estimate:.1e}",
                      str(solution.layout.control_count), str(solution.iterations),
                      f"{solution.solve_s:.3f}")
    console.print(table)


def _print_montecarlo(summary, console) -> None:
    columns = ["alpha", "samples", "draws_ok", "J_nominal", "J_mean", "J_std", "J_std_linear",
               "J_min", "J_max", *(["tf_mean", "tf_std"] if "tf_std" in summary.columns else [])]
    _print_summary(summary, columns, "Monte-Carlo", console)
    _print_limits(summary, "Limits broken by the draws", console)


def _print_closed_loop(summary, console) -> None:
    _print_summary(summary, ["alpha", "J_nominal", "J_mean", "J_std", "J_std_linear",
                             "effort_mean", "track_mean", "sat_time_mean", "draws_failed"],
                   "Closed loop (feedback)", console)
    _print_limits(summary, "Limits broken by the tracked flights", console)


def _print_limits(summary, title: str, console) -> None:
    """The share of the draws that break each limit, the largest excess and 1 - Phi(k),
    where the problem has limits (docs/robust-constraints.md)."""
    columns = [c for c in summary.columns if c.startswith(("violated_", "violation_max_"))]
    if columns:
        _print_summary(summary, ["alpha", *columns], title, console)


def _print_summary(summary, columns: list[str], title: str, console) -> None:
    """A summary frame's columns as a table, numbers to 6 digits."""
    from rich.table import Table

    table = Table(title=title, title_justify="left")
    for column in columns:
        table.add_column(column, justify="right")
    for row in summary.itertuples(index=False):
        values = [getattr(row, c) for c in columns]
        table.add_row(*[f"{v:.6g}" if isinstance(v, float) else str(v) for v in values])
    console.print(table)


@app.command()
def schema():
    """Print the JSON Schema of the problem file (also docs/problem.schema.json)."""
    import json

    from .api import schema as json_schema

    typer.echo(json.dumps(json_schema(), indent=2))


@app.command()
def show(problem: Path = ProblemArg):
    """Print the augmented C-DOC problem: states, co-state equations, conditions, penalty."""
    loaded = _load(problem, phases=True)
    text = loaded.describe()  # builds the NLP and checks the guess
    typer.echo("\n".join(printable(line) for line in text.splitlines()))
    for note in loaded.notes:
        typer.echo(printable(f"note: {note}"))


@app.command()
def solve(problem: Path = ProblemArg,
          alpha: float = typer.Option(None, "--alpha", help="Weight [default: first in file]."),
          out: Path = OutOpt, segments: int = SegmentsOpt, degree: int = DegreeOpt,
          tolerance: float = ToleranceOpt, refine: bool = RefineOpt,
          max_seconds: float = MaxSecondsOpt, max_nodes: int = MaxNodesOpt,
          force: bool = ForceOpt,
          plots: bool = typer.Option(False, "--plots/--no-plots", help="Also write figures."),
          mesh_check: bool = MeshCheckOpt, allow_other_files: bool = AllowOpt):
    """Solve one alpha; write sweep.csv (one row) and trajectory.csv."""
    if alpha is not None and not math.isfinite(alpha):
        raise InputError("command line", "--alpha", "alpha must be finite")
    loaded = _load(problem, phases=True, alpha=None if alpha is None else [alpha],
                   segments=segments, degree=degree, tolerance=_tolerance(tolerance),
                   refine=refine, max_seconds=max_seconds, max_nodes=max_nodes)
    if alpha is None:
        loaded = loaded.only(loaded.alphas[:1])
    if _phased(loaded):
        return _run_phased(loaded, out, "solve", False, force, plots, allow_other_files)
    reporter = _RichReporter()
    run = loaded.run(out, command="solve", progress=reporter,
                     **_options(force=force, plots=plots, mesh_check=mesh_check,
                                allow_other_files=allow_other_files))
    solution = run.solutions[0]
    label = "mu_{}(t0)" if loaded.has_costates else "dJ/d{} (replayed)"
    mu_text = ", ".join(f"{label.format(q)} = {v:.10g}"
                        for q, v in zip(loaded.parameters, solution.mu0))
    typer.echo(f"{loaded.name}  alpha = {solution.alpha:g}  status: {solution.status}")
    typer.echo(f"  J = {solution.J:.10g}   J_s = {solution.J_s:.10g}   "
               f"sensitivity = {solution.sensitivity:.6g}")
    if loaded.free_time:
        typer.echo(f"  tf = {solution.tf:.10g} (free)")
    typer.echo(f"  {mu_text}")
    typer.echo(f"  error estimate: {solution.error_estimate:.2g} (tolerance "
               f"{loaded.tolerance:g}) on {solution.mesh.describe()}")
    typer.echo(f"  iterations: {solution.iterations}   solve time: {solution.solve_s:.3f} s")
    _finish(run, reporter)


@app.command()
def sweep(problem: Path = ProblemArg,
          alpha: str = typer.Option(None, "--alpha", help="Comma-separated weights, e.g. "
                                    "0,10,100 [default: the file's]."),
          jobs: int = JobsOpt, out: Path = OutOpt, segments: int = SegmentsOpt,
          degree: int = DegreeOpt,
          tolerance: float = ToleranceOpt, refine: bool = RefineOpt,
          max_seconds: float = MaxSecondsOpt, max_nodes: int = MaxNodesOpt, force: bool = ForceOpt,
          plots: bool = typer.Option(True, "--plots/--no-plots", help="Write figures."),
          mesh_check: bool = MeshCheckOpt, allow_other_files: bool = AllowOpt):
    """Solve every alpha with continuation; write sweep.csv, trajectory.csv and figures."""
    loaded = _load(problem, phases=True, alpha=_alphas(alpha), segments=segments,
                   degree=degree, tolerance=_tolerance(tolerance), refine=refine,
                   max_seconds=max_seconds, max_nodes=max_nodes)
    if _phased(loaded):
        return _run_phased(loaded, out, "sweep", False, force, plots, allow_other_files)
    reporter = _RichReporter()
    run = loaded.run(out, progress=reporter,
                     **_options(jobs, force, plots, mesh_check=mesh_check,
                                allow_other_files=allow_other_files, reporter=reporter))
    _print_sweep(run, reporter.tables)
    _finish(run, reporter)


@app.command()
def montecarlo(problem: Path = ProblemArg,
               alpha: str = typer.Option(None, "--alpha", help="Comma-separated weights."),
               samples: int = typer.Option(None, "--samples", help="Draws per alpha."),
               seed: int = typer.Option(None, "--seed", help="Seed of the draws."),
               jobs: int = JobsOpt, out: Path = OutOpt, segments: int = SegmentsOpt,
               degree: int = DegreeOpt,
               tolerance: float = ToleranceOpt, refine: bool = RefineOpt,
          max_seconds: float = MaxSecondsOpt, max_nodes: int = MaxNodesOpt, force: bool = ForceOpt,
               plots: bool = typer.Option(True, "--plots/--no-plots", help="Write figures."),
               backend: str = BackendOpt, scheduler: str = SchedulerOpt,
               allow_other_files: bool = AllowOpt, oversubscribe: bool = OversubscribeOpt,
               closed_loop: bool = typer.Option(
                   False, "--closed-loop", help="Also replay each control tracked by the "
                   "file's feedback law on the same draws (closedloop.csv, gains.csv).")):
    """Sweep, then replay each open-loop control on perturbed models; write the spread."""
    loaded = _load(problem, phases=True, alpha=_alphas(alpha), segments=segments,
                   degree=degree, tolerance=_tolerance(tolerance), refine=refine,
                   max_seconds=max_seconds, max_nodes=max_nodes, samples=samples, seed=seed,
                   loop="both" if closed_loop else None)
    if _phased(loaded):
        return _run_phased(loaded, out, "montecarlo", True, force, plots, allow_other_files)
    reporter = _RichReporter()
    run = loaded.run(out, montecarlo=True, progress=reporter,
                     **_options(jobs, force, plots, backend, scheduler,
                                allow_other_files=allow_other_files, reporter=reporter,
                                oversubscribe=oversubscribe))
    _print_sweep(run, reporter.tables)
    if run.summary is not None:
        _print_montecarlo(run.summary, reporter.tables)
    if run.closed_summary is not None:
        _print_closed_loop(run.closed_summary, reporter.tables)
    _finish(run, reporter)


@app.command()
def check(problem: Path = ProblemArg,
          alpha: str = typer.Option(None, "--alpha", help="Comma-separated weights "
                                    "[default: the file's]."),
          times: int = typer.Option(5, "--times", help="Check times spread over [t0, tf)."),
          tol: float = typer.Option(1e-3, "--tol", help="Largest relative error accepted."),
          out: Path = OutOpt, segments: int = SegmentsOpt, degree: int = DegreeOpt,
          tolerance: float = ToleranceOpt, refine: bool = RefineOpt,
          max_seconds: float = MaxSecondsOpt, max_nodes: int = MaxNodesOpt,
          force: bool = ForceOpt, allow_other_files: bool = AllowOpt):
    """Verify Theorem 1: co-states against finite differences of the replayed cost-to-go."""
    if not 1 <= times <= 1000:
        raise InputError("command line", "--times", f"must be between 1 and 1000, got {times}")
    if not (math.isfinite(tol) and tol > 0):
        raise InputError("command line", "--tol", f"must be a positive number, got {tol}")
    loaded = _load(problem, alpha=_alphas(alpha), segments=segments, degree=degree,
                   tolerance=_tolerance(tolerance), refine=refine,
                   max_seconds=max_seconds, max_nodes=max_nodes)
    reporter = _RichReporter()
    result, run = loaded.run_check(out, times=times, tolerance=tol, progress=reporter,
                                   **_options(force=force, plots=False,
                                              allow_other_files=allow_other_files))
    frame = result.table
    _print_check(frame, tol, reporter.tables)
    reporter.note(f"wrote {run.folder / 'check.csv'}")
    if len(frame) and not frame["passed"].all():
        worst = _worst(frame)
        failing = int((~frame["passed"]).sum())
        _fail(f"{failing} co-state check(s) failed (above tol {tol:g}, or no finite "
              f"difference); worst {worst['costate_name']} at alpha={worst['alpha']:g}, "
              f"t={worst['t']:.4g}: rel_error {worst['rel_error']:.3g}", 1)
    _finish(run, reporter)


def _worst(frame):
    """The row with the largest relative error, a check that could not be made (NaN)
    counting as the worst."""
    return frame.loc[frame["rel_error"].fillna(float("inf")).idxmax()]


def _print_check(frame, tol, console) -> None:
    from rich.table import Table

    table = Table(title=f"co-states against finite differences (tol {tol:g})",
                  title_justify="left")
    for column in ["alpha", "co-state", "worst t", "co-state value", "finite difference",
                   "max rel_error", "ok"]:
        table.add_column(column, justify="right")
    for (alpha, name), group in frame.groupby(["alpha", "costate_name"], sort=False):
        worst = _worst(group)
        table.add_row(f"{alpha:g}", name, f"{worst['t']:.4g}", f"{worst['costate']:.6g}",
                      f"{worst['finite_difference']:.6g}", f"{worst['rel_error']:.2e}",
                      "yes" if group["passed"].all() else "NO")
    console.print(table)


@app.command()
def batch(config: Path = typer.Argument(..., help="Run configuration (YAML), see configs/.",
                                        show_default=False),
          out: Path = typer.Option(None, "--out", help="Root folder [default: the config's]."),
          samples: int = typer.Option(None, "--samples", help="Draws per alpha, every problem."),
          alpha: str = typer.Option(None, "--alpha", help="Comma-separated weights, every "
                                    "problem."),
          segments: int = SegmentsOpt, degree: int = DegreeOpt,
          tolerance: float = ToleranceOpt, refine: bool = RefineOpt,
          max_seconds: float = MaxSecondsOpt, max_nodes: int = MaxNodesOpt,
          jobs: int = typer.Option(None, "--jobs", help="Workers [default: the config's]."),
          force: bool = ForceOpt, backend: str = BackendOpt, scheduler: str = SchedulerOpt,
          allow_other_files: bool = AllowOpt, oversubscribe: bool = OversubscribeOpt,
          plots: bool = typer.Option(None, "--plots/--no-plots",
                                     help="Write figures [default: the config's]."),
          baseline: Path = typer.Option(None, "--baseline", help="A previous batch folder: "
                                        "after the run, exit 1 if any table moved from it "
                                        "(as cdoc diff).", show_default=False),
          rtol: float = RtolOpt, atol: float = AtolOpt):
    """Several problems as one study: sweep, Monte-Carlo and figures for each."""
    from .api import load_batch, run_batch

    loaded = load_batch(config, alpha=_alphas(alpha), samples=samples, segments=segments,
                        degree=degree, tolerance=_tolerance(tolerance), refine=refine,
                        max_seconds=max_seconds, max_nodes=max_nodes)
    if baseline is not None and not baseline.is_dir():
        raise InputError("command line", "--baseline", f"no such folder: {baseline}")
    _check_tolerances(rtol, atol)
    root = out if out is not None else loaded.out
    if baseline is not None:
        _refuse_overlap(Path(root), baseline)
    reporter = _RichReporter()
    options = _options(jobs if jobs is not None else loaded.jobs, force,
                       loaded.plots if plots is None else plots, backend, scheduler,
                       allow_other_files=allow_other_files, reporter=reporter,
                       oversubscribe=oversubscribe)
    runs = run_batch(loaded, root, progress=reporter,
                     on_problem=lambda run: _print_run(run, reporter.tables),
                     **options)
    reporter.note(f"wrote {root}/batch_summary.csv, {root}/report.md and one folder per "
                  f"problem under {root}/")
    if baseline is not None and _report_moved(root, baseline, rtol, atol):
        _fail(f"tables moved from the baseline {baseline} (listed above)", 1)
    _finish_draws([(run.problem.name, run) for run in runs])
    failed = [(run.problem.name, s) for run in runs for s in run.failed]
    if failed:
        listing = ", ".join(f"{name} alpha={s.alpha:g}: {s.status}" for name, s in failed)
        _fail(f"{len(failed)} point(s) not solved ({listing})", 1)


def _refuse_overlap(root: Path, baseline: Path) -> None:
    """A batch may not write into its own baseline, nor compare with its own output."""
    out, base = root.resolve(), baseline.resolve()
    if out == base or base.is_relative_to(out) or out.is_relative_to(base):
        raise InputError("command line", "--baseline", f"{baseline} is or holds the batch's "
                         f"--out ({root}): the run would write over what it compares with; "
                         "keep the baseline in another folder")


def _check_tolerances(rtol: float, atol: float) -> None:
    for name, value in (("--rtol", rtol), ("--atol", atol)):
        if not (math.isfinite(value) and value >= 0):
            raise InputError("command line", name, "must be a finite number >= 0")


def _report_moved(results: Path, baseline: Path, rtol: float, atol: float) -> bool:
    """Print what moved between two results folders; True when anything did."""
    from .api import diff as compare_folders

    try:
        found = compare_folders(results, baseline, rtol, atol)
    except ValueError as error:
        raise InputError("command line", "diff", str(error).removeprefix("diff: ")) from None
    moved, compared, total = found.moved, found.compared, found.total
    shown = 50
    for item in moved[:shown]:
        typer.echo(str(item))
    if total > shown:
        typer.echo(f"... and {total - shown:,} more")
    typer.echo(f"{compared} tables compared (rtol {rtol:g}, atol {atol:g}, timing columns "
               f"left out): {f'{total:,}' if total else 'nothing'} moved", err=bool(total))
    return bool(total)


@app.command()
def diff(baseline: Path = typer.Argument(..., help="The folder to compare with (the old "
                                         "one).", show_default=False),
         results: Path = typer.Argument(..., help="A results (or batch) folder (the new "
                                        "one).", show_default=False),
         rtol: float = RtolOpt, atol: float = AtolOpt):
    """Compare every table of two results folders, old first (as diff); exit 1 when
    anything moved."""
    for name, folder in (("BASELINE", baseline), ("RESULTS", results)):
        if not folder.is_dir():
            raise InputError("command line", name, f"no such folder: {folder}")
    _check_tolerances(rtol, atol)
    _note_order(baseline, results)
    if _report_moved(results, baseline, rtol, atol):
        raise typer.Exit(1)


def _note_order(baseline: Path, results: Path) -> None:
    """Until 0.6 `cdoc diff` took RESULTS first: say so when the BASELINE looks newer."""
    runs = [folder / "run.yaml" for folder in (baseline, results)]
    if all(run.is_file() and not run.is_symlink() for run in runs) and \
            runs[0].lstat().st_mtime > runs[1].lstat().st_mtime:
        typer.echo(f"cdoc: note: {baseline} was written after {results}; cdoc diff takes "
                   "the baseline (old) first, then the results (new), since 0.6: swap "
                   "them if that is not what you meant", err=True)


@app.command()
def compare(problem: Path = ProblemArg,
            methods: str = typer.Option(None, "--methods", help="Comma-separated methods "
                                        "[default: all, costate,sensitivity-matrix,"
                                        "sensitivity-function]."),
            alpha: str = typer.Option(None, "--alpha", help="Comma-separated weights."),
            samples: int = typer.Option(None, "--samples", help="Draws per alpha."),
            seed: int = typer.Option(None, "--seed", help="Seed of the draws."),
            jobs: int = JobsOpt,
            out: Path = typer.Option(None, "--out", help="Output folder [default: "
                                     "results/<name>/compare]."),
            segments: int = SegmentsOpt, degree: int = DegreeOpt,
            tolerance: float = ToleranceOpt, refine: bool = RefineOpt,
          max_seconds: float = MaxSecondsOpt, max_nodes: int = MaxNodesOpt, force: bool = ForceOpt,
            allow_other_files: bool = AllowOpt, oversubscribe: bool = OversubscribeOpt,
            closed_loop: bool = typer.Option(
                False, "--closed-loop", help="Also replay each method's controls tracked "
                "by the file's feedback law (closed-loop columns in compare.csv).")):
    """Sweep and Monte-Carlo of each method on the same draws: compare.csv and a figure."""
    from .api import methods as known_methods

    loaded = _load(problem, alpha=_alphas(alpha), segments=segments,
                   degree=degree, tolerance=_tolerance(tolerance), refine=refine,
                   max_seconds=max_seconds, max_nodes=max_nodes, samples=samples, seed=seed,
                   loop="both" if closed_loop else None)
    reporter = _RichReporter()
    every, takers = known_methods(), known_methods(loaded)
    if methods is None and len(takers) < len(every):
        reporter.note("a free final time: comparing " + ", ".join(takers) + " only (the "
                      "other methods do not take a free tf)")
    methods = methods if methods is not None else ",".join(takers)
    chosen = [m.strip() for m in methods.split(",") if m.strip()]
    for method in chosen:
        if method not in every:
            raise InputError("command line", "--methods", f"unknown method {method!r} "
                             f"(expected {', '.join(every)})")
        if method not in takers and method == "feedback" and loaded.spec.feedback is None:
            raise InputError("command line", "--methods", "feedback needs the file's "
                             "feedback block (feedback: {law: tvlqr, Q: ..., R: ...})")
        if method not in takers:
            raise InputError("command line", "--methods", f"{method} does not take a free "
                             f"final time (time.final is a mapping); use {', '.join(takers)}")
    if not chosen or len(set(chosen)) != len(chosen):
        raise InputError("command line", "--methods", "name each method once")
    comparison = loaded.run_compare(chosen, out, progress=reporter,
                                    **_options(jobs, force, allow_other_files=allow_other_files,
                                               reporter=reporter, oversubscribe=oversubscribe))
    root = comparison.folder
    _print_compare(comparison.table, reporter.tables)
    reporter.note(f"wrote {root}/compare.csv, {root}/compare.png and one folder per method")
    failed = [(run.problem.method, s) for run in comparison.runs for s in run.failed]
    if failed:
        listing = ", ".join(f"{m} alpha={s.alpha:g}: {s.status}" for m, s in failed)
        _fail(f"{len(failed)} point(s) not solved ({listing})", 1)


def _print_compare(frame, console) -> None:
    from rich.table import Table

    table = Table(title="methods compared on the same draws", title_justify="left")
    columns = ["method", "alpha", "states", "nlp_variables", "iterations", "J", "J_std",
               *[c for c in ("J_std_closed", "effort_mean") if c in frame.columns]]
    for column in columns:
        table.add_column(column, justify="right")
    for row in frame.itertuples(index=False):
        table.add_row(*[f"{getattr(row, c):.6g}" if isinstance(getattr(row, c), float)
                        else str(getattr(row, c)) for c in columns])
    console.print(table)


@app.command()
def frontier(problem: Path = ProblemArg,
             points: int = typer.Option(12, "--points", help="Bounds on the frontier."),
             bound: str = typer.Option("sensitivity", "--bound", help="sensitivity: "
                                       "Problem 1, min J s.t. J_c <= D; cost: Problem 2, "
                                       "min J_c s.t. J <= J_bar."),
             alpha: str = typer.Option(None, "--alpha", help="The sweep that spans the "
                                       "bounds [default: the file's]."),
             out: Path = typer.Option(None, "--out", help="Output folder [default: "
                                      "results/<name>/frontier]."),
             segments: int = SegmentsOpt, degree: int = DegreeOpt,
             tolerance: float = ToleranceOpt, refine: bool = RefineOpt,
          max_seconds: float = MaxSecondsOpt, max_nodes: int = MaxNodesOpt, force: bool = ForceOpt,
             allow_other_files: bool = AllowOpt):
    """The paper's Problems 1 and 2 as constraints, with the alpha sweep on the frontier."""
    if bound not in ("sensitivity", "cost"):
        raise InputError("command line", "--bound", f"expected sensitivity or cost, got "
                         f"{bound!r}")
    if not 2 <= points <= 500:
        raise InputError("command line", "--points", f"must be between 2 and 500, got {points}")
    loaded = _load(problem, alpha=_alphas(alpha), segments=segments, degree=degree,
                   tolerance=_tolerance(tolerance), refine=refine,
                   max_seconds=max_seconds, max_nodes=max_nodes)
    reporter = _RichReporter()
    front = loaded.run_frontier(bound, points, out, progress=reporter,
                                **_options(force=force, allow_other_files=allow_other_files))
    root, statuses = front.folder, front.table["status"]
    reporter.note(f"wrote {root}/frontier.csv, {root}/sweep.csv and {root}/frontier.png")
    if not len(statuses):
        _fail("the alpha sweep has no solved point with a positive sensitivity to span", 1)
    failed = int((statuses != "solved").sum())
    if failed:
        _fail(f"{failed} of {len(statuses)} frontier points not solved", 1)


def _is_usage_error(error: Exception) -> bool:
    """Click's usage errors (typer vendors click, so match by shape, not by class)."""
    return hasattr(error, "format_message") and getattr(error, "exit_code", None) == 2


def main() -> None:
    """Entry point: one-line errors with exit code 2, never a traceback for bad input."""
    command = typer.main.get_command(app)
    arguments = sys.argv[1:] or ["--help"]  # bare `cdoc`: the help, as `cdoc --help`
    stop_on_sigterm()  # SIGTERM stops cdoc as Ctrl-C does: kept results, no orphans
    try:
        _run(command, arguments)
    finally:
        finishing()


def _run(command, arguments: list[str]) -> None:
    try:
        code = command.main(args=arguments, prog_name="cdoc", standalone_mode=False)
    except InputError as error:
        typer.echo(f"cdoc: {error}", err=True)
        sys.exit(2)
    except KeyboardInterrupt:
        _interrupted()
    except OSError as error:  # disk full, permissions: one line, not a traceback
        where = f"{error.filename}: " if error.filename else ""
        typer.echo(printable(f"cdoc: cannot write results: {where}"
                             f"{error.strerror or error}"), err=True)
        sys.exit(1)
    except Exception as error:
        if type(error).__name__ == "Abort":
            # Click turns both Ctrl-C and an EOFError into Abort: only the first is ours.
            if isinstance(error.__cause__, EOFError):
                typer.echo(printable(f"cdoc: unexpected end of a file ({error.__cause__})"),
                           err=True)
                sys.exit(1)
            _interrupted()
        if not _is_usage_error(error):
            _internal_error(error)
        message = " ".join(error.format_message().split())  # type: ignore[attr-defined]
        typer.echo(printable(f"cdoc: {message} (see cdoc --help)"), err=True)
        sys.exit(2)
    if code == 130:  # typer turns KeyboardInterrupt into exit code 130
        _interrupted()
    sys.exit(code if isinstance(code, int) else 0)


def _internal_error(error: BaseException):
    """An error cdoc did not foresee: one line naming it, exit code 1 (the traceback with
    CDOC_TRACEBACK=1, for a bug report)."""
    if os.environ.get("CDOC_TRACEBACK"):
        raise error
    text = " ".join(str(error).split())[:300]
    typer.echo(printable(f"cdoc: internal error: {type(error).__name__}: {text} (please "
                         "report it; CDOC_TRACEBACK=1 shows where)"), err=True)
    sys.exit(1)


def _interrupted():
    typer.echo(f"cdoc: {'terminated' if terminated() else 'interrupted'}; the alphas "
               "solved so far are kept and a re-run resumes", err=True)
    sys.exit(143 if terminated() else 130)

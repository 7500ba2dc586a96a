"""cdoc's Python API: the studies of the command line, in memory, for notebooks and scripts.

    import cdoc_cli as cdoc

    problem = cdoc.load("problems/zermelo.yaml", segments=10)  # a path or a dict
    sweep = problem.sweep([0, 100, 10000])       # .table: sweep.csv as a DataFrame
    spread = problem.montecarlo(sweep, samples=200)
    spread.summary                               # montecarlo_summary.csv
    spread.save_figures("figures")               # the PNGs a run writes

Every result holds pandas DataFrames with the columns of the CSV files (docs/commands.md, Outputs;
docs/problem-format.md) and the solved alphas (`solutions`). Nothing is written unless
asked (`save_figures`). The commands are here too, writing results folders as the
command line does (it calls nothing else): `Problem.run` (sweep, montecarlo),
`run_check`, `run_compare`, `run_frontier`, and `load_batch` with `run_batch`, `diff`,
`schema`. Bad input raises `cdoc_cli.InputError` naming the source and the YAML path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

from ._model.spec import Overrides, ProblemSpec, parse_spec, resolve
from ._numerics.control_law import ControlLaw, OpenLoop
from .errors import InputError
from .progress import Reporter

__all__ = ["RUN_OPTIONS", "Batch", "CheckResult", "ClosedLoopResult", "Comparison",
           "ControlLaw", "Diff", "Frontier", "InputError", "MonteCarloResult", "OpenLoop",
           "PhasedProblem", "Problem", "Reporter", "Run", "Solved", "SweepResult", "diff", "load",
           "load_batch", "methods", "reach_scheduler", "run_batch", "schema"]

# What Problem.run and the other runs take besides the folder, with their defaults.
RUN_OPTIONS = MappingProxyType({"jobs": 1, "force": False, "plots": True, "scheduler": None,
                                "mesh_check": False, "allow_other_files": False})


def load(source: str | Path | dict, **overrides) -> Problem | PhasedProblem:
    """A problem from a file path or from the dict a YAML file would give, with optional
    overrides of the file's values: alpha (a list), segments, degree, samples, seed,
    tolerance, refine, loop (montecarlo.loop: open, closed or both), max_seconds,
    max_nodes, scaling (transcription.scaling: auto or none)."""
    from ._model.phases import is_phased
    from ._model.yamlfile import read_yaml

    data = source if isinstance(source, dict) else read_yaml(source)
    name = "<dict>" if isinstance(source, dict) else str(source)
    if is_phased(data):
        return PhasedProblem.of(data, name, Overrides(**overrides))
    return Problem(resolve(parse_spec(data, name), Overrides(**overrides), name), name)


class Solved:
    """One solved alpha, labelled: `mu0`, `x0` and `x_final` are pandas Series keyed by
    name, `trajectory` a DataFrame with a column per state, control and added state, and
    `control(t)` has the shape of t (a leading axis per control when there are several).
    The internal solution is `.solution`."""

    def __init__(self, problem: Problem, solution):
        self.problem, self.solution = problem, solution

    alpha = property(lambda self: self.solution.alpha)
    status = property(lambda self: self.solution.status)
    message = property(lambda self: self.solution.message)
    J = property(lambda self: self.solution.J)
    J_s = property(lambda self: self.solution.J_s)
    sensitivity = property(lambda self: self.solution.sensitivity)
    tf = property(lambda self: self.solution.tf)
    error_estimate = property(lambda self: self.solution.error_estimate)
    mesh = property(lambda self: self.solution.mesh)

    @property
    def solved(self) -> bool:
        """Accurate to the tolerance and checked (`status` is `solved`)."""
        return self.solution.solved

    @property
    def mu0(self) -> pd.Series:
        """dJ/dp at p0, by parameter."""
        import pandas as pd

        return pd.Series(self.solution.mu0, index=self.problem.parameters, name="mu0")

    @property
    def x0(self) -> pd.Series:
        import pandas as pd

        return pd.Series(self.solution.x0, index=self.problem.states, name="x0")

    @property
    def x_final(self) -> pd.Series:
        import pandas as pd

        n = len(self.problem.states)
        return pd.Series(self.solution.Z[:n, -1], index=self.problem.states, name="x_final")

    @property
    def trajectory(self) -> pd.DataFrame:
        """trajectory.csv's rows of this alpha, without the alpha column."""
        from ._studies.tables import trajectory_frame

        frame = trajectory_frame(self.problem.study, [self.solution]).to_frame()
        return frame.drop(columns="alpha")

    def control(self, t):
        """u(t): the shape of t for one control, (controls, *shape of t) for several."""
        times = np.asarray(t, dtype=float)
        values = self.solution.control(times.ravel())
        shaped = values.reshape((values.shape[0], *times.shape))
        return shaped[0] if shaped.shape[0] == 1 else shaped

    def __repr__(self) -> str:
        mu0 = ", ".join(f"{q}: {v:.6g}" for q, v in self.mu0.items())
        return (f"Solved({self.problem.name}, alpha={self.alpha:g}, {self.status}, "
                f"J={self.J:.10g}, mu0={{{mu0}}}, {self.mesh.describe()})")

    def _repr_html_(self) -> str:
        from html import escape

        rows = [("problem", self.problem.name), ("alpha", f"{self.alpha:g}"),
                ("status", self.status), ("J", f"{self.J:.10g}"),
                *[(f"mu0_{q}", f"{v:.6g}") for q, v in self.mu0.items()],
                ("error estimate", f"{self.error_estimate:.2g}"),
                ("mesh", self.mesh.describe())]
        body = "".join(f"<tr><th>{escape(k)}</th><td>{escape(str(v))}</td></tr>"
                       for k, v in rows)
        return f"<table>{body}</table>"


@dataclass(repr=False)
class SweepResult:
    """Solved alphas: `table` (sweep.csv) and `trajectories` (trajectory.csv), each a
    DataFrame made when first asked for; `sweep[alpha]` is that alpha's `Solved`."""

    problem: Problem
    solutions: list

    def __getitem__(self, alpha: float) -> Solved:
        for solution in self.solutions:
            if solution.alpha == float(alpha):
                return Solved(self.problem, solution)
        raise KeyError(f"alpha {alpha:g} is not in this sweep "
                       f"({', '.join(f'{s.alpha:g}' for s in self.solutions)})")

    def __repr__(self) -> str:
        statuses = [s.status for s in self.solutions]
        solved = sum(status == "solved" for status in statuses)
        return (f"SweepResult({self.problem.name}: {len(statuses)} alpha, {solved} solved; "
                f"alpha {', '.join(f'{s.alpha:g}' for s in self.solutions)})")

    @cached_property
    def table(self):
        from ._studies.tables import sweep_frame

        return sweep_frame(self.problem.study, self.solutions).to_frame()

    @cached_property
    def trajectories(self):
        from ._studies.tables import trajectory_frame

        return trajectory_frame(self.problem.study, self.solutions).to_frame()

    @property
    def solved(self) -> bool:
        """Every alpha solved (accurate to the tolerance and checked)."""
        return all(s.solved for s in self.solutions)

    def save_figures(self, folder: str | Path) -> list[Path]:
        """The trajectory figures (trajectories, mu^2, controls, summary) as PNGs."""
        return _figures(self.problem, folder, self.trajectories)


def _short(result) -> str:
    table = result.table
    return (f"{type(result).__name__}({result.sweep.problem.name}: {len(table)} rows, "
            f"{table['alpha'].nunique() if len(table) else 0} alpha, "
            f"{result.draws.shape[1]} draws)")


@dataclass(repr=False)
class MonteCarloResult:
    """Each solved control replayed on the draws: `table` (montecarlo.csv) and `summary`
    (montecarlo_summary.csv); `draws` (l, samples)."""

    sweep: SweepResult
    table: pd.DataFrame
    summary: pd.DataFrame
    draws: np.ndarray = field(repr=False)
    replay: dict = field(default_factory=dict)  # alpha -> how its draws were replayed
    notes: list = field(default_factory=list)  # why a replay was not compiled, if it was not

    __repr__ = _short

    def save_figures(self, folder: str | Path) -> list[Path]:
        """The figures of a Monte-Carlo run (with the spread and the trade-off) as PNGs."""
        return _figures(self.sweep.problem, folder, self.sweep.trajectories, self.table,
                        self.summary)


@dataclass(repr=False)
class ClosedLoopResult:
    """Each solved control tracked by the file's feedback law on the draws: `table`
    (closedloop.csv), `summary` (closedloop_summary.csv), `gains` (gains.csv); `draws`
    (l, samples). docs/closed-loop.md defines every column."""

    sweep: SweepResult
    table: pd.DataFrame
    summary: pd.DataFrame
    gains: pd.DataFrame
    draws: np.ndarray = field(repr=False)

    __repr__ = _short


@dataclass
class CheckResult:
    """`cdoc check`: co-states against finite differences of the replayed cost-to-go;
    `table` (check.csv), `passed` when every row is within `tolerance`."""

    table: pd.DataFrame
    tolerance: float

    @property
    def passed(self) -> bool:
        return bool(self.table["passed"].all())


@dataclass
class Run:
    """A results folder that a run wrote (`Problem.run` and the commands): its files, the
    solved alphas, and, with Monte-Carlo, the summary frame and the draws that failed."""

    problem: Problem
    folder: Path
    written: list[Path]
    solutions: list
    summary: pd.DataFrame = None  # montecarlo_summary.csv as a DataFrame, with Monte-Carlo
    failed_draws: dict = field(default_factory=dict)  # alpha -> {status: count}
    replay: dict = field(default_factory=dict)
    closed_summary: pd.DataFrame = None  # closedloop_summary.csv, with a closed loop
    closed_failed_draws: dict = field(default_factory=dict)  # as failed_draws, closed loop

    @property
    def failed(self) -> list:
        """The alphas not solved (any status but `solved`)."""
        return [s for s in self.solutions if not s.solved]

    @classmethod
    def of(cls, problem: Problem, outcome) -> Run:
        return cls(problem, outcome.folder.folder, list(outcome.written), outcome.solutions,
                   outcome.summary, outcome.failed_draws, outcome.replay,
                   outcome.closed_summary, outcome.closed_failed_draws)


@dataclass
class Comparison:
    """`cdoc compare`: compare.csv as `table`, each method's run, the root folder."""

    table: pd.DataFrame
    runs: list[Run]
    folder: Path


@dataclass
class Frontier:
    """`cdoc frontier`: frontier.csv as `table` (bound, J, J_c, status), its folder."""

    table: pd.DataFrame
    folder: Path


@dataclass
class Batch:
    """A run configuration (configs/): its settings and its problems, resolved."""

    config: Path
    out: Path
    jobs: int
    plots: bool
    problems: list  # Problem, or PhasedProblem for a multi-phase file


@dataclass
class Diff:
    """`cdoc diff`: every number that moved beyond tolerance, and the tables compared."""

    moved: list  # each prints as "file row k (key) column: old -> new"; the first `limit`
    compared: int
    total: int = 0  # every moved value, also those past the first `limit`


class Problem:
    """A loaded problem: its spec, built once (the NLP included) on first use."""

    def __init__(self, spec: ProblemSpec, source: str = "<dict>", mesh=None):
        self.spec, self.source = spec, source
        self._mesh = mesh
        self._study = None

    # -- what the problem is -------------------------------------------------------------

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def alphas(self) -> list[float]:
        """The file's alphas (after the overrides), in the file's order."""
        return list(self.spec.alphas)

    @property
    def states(self) -> list[str]:
        return list(self.spec.states)

    @property
    def controls(self) -> list[str]:
        return list(self.spec.controls)

    @property
    def parameters(self) -> list[str]:
        """The uncertain parameters, in the order of mu0 and of the draws."""
        return list(self.spec.parameters)

    @property
    def nominal(self) -> pd.Series:
        """p0, the parameters' nominal values, by name."""
        import pandas as pd

        return pd.Series(self.study.problem.p0.copy(), index=self.parameters, name="p0")

    def __repr__(self) -> str:
        return (f"Problem({self.name}: {len(self.states)} states, {len(self.controls)} "
                f"controls, parameters {', '.join(self.parameters)}; method {self.method}; "
                f"alpha {', '.join(f'{a:g}' for a in self.alphas)})")

    @property
    def free_time(self) -> bool:
        return self.spec.time.free

    @property
    def method(self) -> str:
        return self.spec.desensitize.method

    @property
    def has_costates(self) -> bool:
        """The method carries co-states (C-DOC), so mu(t0) is dJ/dp and `check` applies."""
        from ._model.formulations import METHODS

        return METHODS[self.method].has_costates

    @property
    def tolerance(self) -> float:
        """The relative accuracy every solve is refined to and checked against."""
        return self.spec.transcription.tolerance

    @property
    def mesh(self):
        """The mesh solves start on (the file's, or the one given to `on_mesh`)."""
        return self.study.mesh

    @property
    def notes(self) -> list[str]:
        """What the problem's build noticed (free final time, unused keys), one line each."""
        return list(self.study.notes)

    @property
    def study(self):
        """The internal Study (private: its interface may change)."""
        if self._study is None:
            from ._studies.study import Study

            self._study = Study(self.spec, self.source, mesh=self._mesh)
        return self._study

    def only(self, alphas) -> Problem:
        """The same problem with other alphas (a new Problem, built again on first use)."""
        return Problem(resolve(self.spec, Overrides(alpha=self._checked(alphas, "only: alphas")),
                               self.source), self.source, self._mesh)

    def on_mesh(self, mesh) -> Problem:
        """The same problem started on `mesh` (a solution's `mesh`, say) instead of the
        file's."""
        return Problem(self.spec, self.source, mesh)

    def describe(self) -> str:
        """What `cdoc show` prints: the augmented problem in the file's notation."""
        from ._outputs.describe import describe

        return describe(self.study.augmented, self.study.mesh, self.spec.alphas,
                        self.spec.transcription.method)

    # -- in memory ---------------------------------------------------------------------

    def solve(self, alpha: float | None = None) -> Solved:
        """One alpha (default: the file's first), solved, refined and checked."""
        value = self.spec.alphas[0] if alpha is None else alpha
        sweep = self._sweep_of(self._checked([value], "solve: alpha"), warm=True)
        return Solved(self, sweep.solutions[0])

    def solve_nlp(self, alpha: float, sequenced: bool = True):
        """The NLP on `mesh` solved from the file's guess, and nothing else: no error
        estimate, refinement or replay check (so its status is IPOPT's). On a mesh of 80
        segments or more it starts from the solution of a mesh a quarter the size, as
        every solve does (mesh sequencing; `sequenced=False`: IPOPT from the guess, what
        a hand-written transcription does). For timing and for one's own loops."""
        if sequenced:
            from ._numerics.sequencing import first_solve

            return first_solve(self.study.nlps, float(alpha))
        return self.study.transcription.solve(float(alpha))

    def sweep(self, alphas=None, warm: bool = True) -> SweepResult:
        """Every alpha (default: the file's) in increasing order, each started from the
        previous solution (`warm=False`: each from the file's guess)."""
        alphas = self.spec.alphas if alphas is None else self._checked(alphas, "sweep: alphas")
        return self._sweep_of(alphas, warm)

    def _sweep_of(self, alphas: list[float], warm: bool) -> SweepResult:
        study = self.study
        solutions = study.sweep(alphas) if warm else \
            [study.solve(alpha) for alpha in sorted(set(alphas))]
        return SweepResult(self, solutions)

    def montecarlo(self, sweep: SweepResult | None = None, samples: int | None = None,
                   seed: int | None = None, jobs: int = 1,
                   compile_cache: str | Path | None = None,
                   control_law=None) -> MonteCarloResult:
        """Replay the solved controls of `sweep` (default: the file's sweep) on `samples`
        draws from `seed` (default: the file's), on `jobs` local workers. With a
        `compile_cache` folder the replay is compiled as `solver.compile` says (the
        library kept there); without one it is interpreted. `control_law(solution)` gives
        the ControlLaw each alpha's control is applied by (default: OpenLoop)."""
        from ._model.spec import MAX_TABLE_CELLS
        from ._studies.montecarlo import montecarlo
        from ._studies.tables import montecarlo_frame, montecarlo_summary

        if samples is not None:
            width = len(self.alphas) * (4 + len(self.parameters) + len(self.states))
            _require_int("montecarlo: samples", samples, 1, MAX_TABLE_CELLS // width)
        if compile_cache is not None and not isinstance(compile_cache, (str, Path)):
            raise TypeError("montecarlo: compile_cache must be a folder path, not "
                            f"{type(compile_cache).__name__}")
        sweep, draws = self._draws("montecarlo", sweep, seed, jobs, samples)
        if control_law is not None and not callable(control_law):
            raise TypeError("montecarlo: control_law must be a callable of a solution "
                            "(a ControlLaw class such as OpenLoop, or a function)")
        result = montecarlo(self.study, sweep.solutions, draws, jobs=jobs,
                            control_law=None if control_law is None else
                            (lambda solution: control_law(solution.control)
                             if isinstance(control_law, type) else control_law(solution)),
                            compiled_in=None if compile_cache is None else str(compile_cache))
        return MonteCarloResult(sweep, montecarlo_frame(self.study, result),
                                montecarlo_summary(self.study, sweep.solutions, result), draws,
                                result.replay, result.notes)

    def closed_loop(self, sweep: SweepResult | None = None, samples: int | None = None,
                    seed: int | None = None, jobs: int = 1) -> ClosedLoopResult:
        """Replay the solved controls of `sweep` (default: the file's sweep) tracked by
        the file's `feedback` law on the draws of `samples` and `seed` (the open loop's,
        by default the file's), on `jobs` local workers."""
        from ._studies.closedloop import closed_loop
        from ._studies.tables import closedloop_frame, closedloop_summary, gains_frame

        if self.spec.feedback is None:
            raise InputError(self.source, "feedback", "required key is missing: a closed "
                             "loop needs its law, feedback: {law: tvlqr, Q: ..., R: ...}")
        if samples is not None:
            _require_int("closed_loop: samples", samples, 1, 10_000_000)
        sweep, draws = self._draws("closed_loop", sweep, seed, jobs, samples)
        result = closed_loop(self.study, sweep.solutions, draws, jobs=jobs)
        return ClosedLoopResult(sweep, closedloop_frame(self.study, result),
                                closedloop_summary(self.study, sweep.solutions, result),
                                gains_frame(self.study, result), draws)

    def check(self, sweep: SweepResult | None = None, times: int = 5,
              tolerance: float = 1e-3) -> CheckResult:
        """lambda(t) and mu(t) of each solved alpha against central differences of the
        replayed cost-to-go at `times` times in [t0, tf)."""
        from ._studies.verify import check_table

        _require_int("check: times", times, 1, 10_000)
        _require_number("check: tolerance", tolerance, above=0.0)
        self._check_costates()
        sweep = sweep if sweep is not None else self.sweep()
        return CheckResult(check_table(self.study, sweep.solutions, times, tolerance),
                           tolerance)

    # -- results folders (what the commands write) -------------------------------------

    def run(self, out: str | Path | None = None, *, montecarlo: bool = False,
            command: str | None = None, progress: Reporter | None = None,
            **options) -> Run:
        """`cdoc sweep` (`montecarlo=True`: `cdoc montecarlo`): solve, replay, write the
        tables, figures and run.yaml to `out` (default results/<name>). Options: jobs,
        force, plots, scheduler, mesh_check, allow_other_files (RUN_OPTIONS)."""
        from ._studies.runs import run_sweep

        command = command or ("montecarlo" if montecarlo else "sweep")
        outcome = run_sweep(self.spec, _run_options(out, options), progress, command=command,
                            with_montecarlo=montecarlo, source=self.source, study=self.study)
        return Run.of(self, outcome)

    def run_check(self, out: str | Path | None = None, *, times: int = 5,
                  tolerance: float = 1e-3, progress: Reporter | None = None,
                  **options) -> tuple[CheckResult, Run]:
        """`cdoc check`: the sweep's folder, and check.csv in it."""
        from ._studies.runs import run_check

        _require_int("run_check: times", times, 1, 10_000)
        _require_number("run_check: tolerance", tolerance, above=0.0)
        self._check_costates()
        frame, outcome = run_check(self.spec, times, tolerance,
                                   _run_options(out, {"plots": False, **options}),
                                   progress or Reporter(), self.source, self.study)
        return CheckResult(frame, tolerance), Run.of(self, outcome)

    def run_compare(self, methods: list[str], out: str | Path | None = None, *,
                    progress: Reporter | None = None, **options) -> Comparison:
        """`cdoc compare`: each method's sweep and Monte-Carlo on the same draws, one folder
        each under `out` (default results/<name>/compare), compare.csv and a figure."""
        from ._studies.runs import run_compare

        frame, outcomes, root = run_compare(self.spec, methods, _run_options(out, options),
                                            progress or Reporter(), self.source)
        return Comparison(frame, [Run.of(Problem._built(o.study, self.source), o)
                                  for o in outcomes], root)

    def run_frontier(self, bound: str = "sensitivity", points: int = 12,
                     out: str | Path | None = None, *, progress: Reporter | None = None,
                     **options) -> Frontier:
        """`cdoc frontier`: the alpha sweep, then Problem 1 (`bound="sensitivity"`) or 2
        (`"cost"`) at `points` bounds spanning it; frontier.csv, sweep.csv, a figure."""
        from ._studies.runs import run_frontier

        frame, _, root = run_frontier(self.spec, bound, points, _run_options(out, options),
                                      progress or Reporter(), self.source, self.study)
        return Frontier(frame, root)

    def _draws(self, caller: str, sweep, seed, jobs: int, samples):
        """(the sweep, default the file's; the draws of `samples` and `seed`), the
        arguments checked, for montecarlo and closed_loop."""
        from ._studies.montecarlo import draw_parameters

        if seed is not None:
            _require_int(f"{caller}: seed", seed, -(2**63), 2**64 - 1)
        _require_int(f"{caller}: jobs", jobs, 1, 256)
        if sweep is not None and not isinstance(sweep, SweepResult):
            raise TypeError(f"{caller}: sweep must be a SweepResult, not "
                            f"{type(sweep).__name__}")
        sweep = sweep if sweep is not None else self.sweep()
        settings = self.spec.montecarlo
        draws = draw_parameters(self.spec, settings.samples if samples is None else samples,
                                settings.seed if seed is None else seed)
        return sweep, draws

    def _checked(self, alphas, argument: str) -> list[float]:
        """The alphas of an argument, checked as the file's `desensitize.alpha` is
        (numbers, not text or bytes; each finite, >= 0 and at most MAX_ALPHA), or
        InputError naming the argument (not a file key)."""
        import numbers

        from ._model.spec import MAX_ALPHA

        if isinstance(alphas, (str, bytes)) or not hasattr(alphas, "__iter__"):
            alphas = [alphas]
        values = list(alphas)
        wrong = [a for a in values if isinstance(a, bool) or not isinstance(a, numbers.Real)]
        if wrong:
            raise InputError("argument", argument, f"expected numbers, got {wrong[0]!r}")
        values = [float(a) for a in values]
        bad = [a for a in values if not np.isfinite(a) or not 0 <= a <= MAX_ALPHA]
        if not values or bad:
            raise InputError("argument", argument, "give at least one alpha, each finite, "
                             f">= 0 and at most {MAX_ALPHA:g}" +
                             (f" (got {bad[0]:g})" if bad else ""))
        return values

    def _check_costates(self) -> None:
        if not self.has_costates:
            raise InputError(self.source, "desensitize.method", "cdoc check verifies "
                             f"co-states; method {self.method} carries none")

    @classmethod
    def _built(cls, study, source: str) -> Problem:
        problem = cls(study.spec, source)
        problem._study = study
        return problem


def _figures(problem: Problem, folder, trajectories, samples=None, summary=None) -> list[Path]:
    from ._outputs.plots import plot_study

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    model = problem.study.problem
    return plot_study(lambda name: folder / name, model.title, model.states, model.controls,
                      model.parameters, trajectories, samples, summary)


def _run_options(out, options: dict):
    from ._studies.runs import RunOptions

    unknown = set(options) - set(RUN_OPTIONS)
    if unknown:
        raise TypeError(f"unknown run options: {', '.join(sorted(unknown))} (expected "
                        f"{', '.join(RUN_OPTIONS)})")
    options = {**RUN_OPTIONS, **options}
    _require_int("jobs", options["jobs"], 1, 256)
    for flag in ("force", "plots", "mesh_check", "allow_other_files"):
        if not isinstance(options[flag], bool):
            raise TypeError(f"{flag} must be True or False, not {options[flag]!r}")
    scheduler = options["scheduler"]
    if scheduler is not None:
        if not isinstance(scheduler, str) or not scheduler.strip():
            raise TypeError(f"scheduler must be an address (a string), not {scheduler!r}")
        import importlib.util

        if importlib.util.find_spec("distributed") is None:
            raise ValueError("scheduler: a Dask cluster needs dask.distributed, which is not "
                             "installed (pip install 'cdoc-cli[dask]')")
    if out is not None and not isinstance(out, (str, Path)):
        raise TypeError(f"out must be a folder path, not {type(out).__name__}")
    return RunOptions(out=None if out is None else Path(out), **options)


class PhasedProblem:
    """A loaded multi-phase problem (docs/phases.md): each phase built once, on first use.
    `sweep()` gives a PhasedSolution per alpha (`.phases`: a solution per phase, `.joins`,
    `.mu0`); `montecarlo()` the draws replayed through every phase; `run()` what
    `cdoc sweep` / `cdoc montecarlo` write."""

    def __init__(self, spec, source: str):
        self.spec, self.source = spec, source
        self._study = None

    @classmethod
    def of(cls, data: dict, source: str, overrides: Overrides) -> PhasedProblem:
        from ._model.phases import parse_phased, with_overrides

        return cls(parse_phased(with_overrides(data, overrides.changes()), source), source)

    name = property(lambda self: self.spec.name)
    alphas = property(lambda self: list(self.spec.alphas))
    phase_names = property(lambda self: list(self.spec.phase_names))
    joins = property(lambda self: list(self.spec.joins))
    parameters = property(lambda self: list(self.spec.first.parameters))
    tolerance = property(lambda self: self.spec.first.transcription.tolerance)
    has_costates = True
    free_time = property(lambda self: self.spec.phases[-1].time.free)

    @property
    def study(self):
        """The internal PhasedStudy (private: its interface may change)."""
        if self._study is None:
            from ._studies.phased import PhasedStudy

            self._study = PhasedStudy(self.spec)
        return self._study

    @property
    def notes(self) -> list[str]:
        return self.study.notes

    def describe(self) -> str:
        """What `cdoc show` prints: every phase and every join's conditions."""
        from ._outputs.describe import describe_phases

        return describe_phases(self.study)

    def only(self, alphas) -> PhasedProblem:
        """The same problem with only these alphas."""
        from dataclasses import replace as replaced

        phases = [spec.model_copy(update={"desensitize": spec.desensitize.model_copy(
            update={"alpha": list(alphas)})}) for spec in self.spec.phases]
        return PhasedProblem(replaced(self.spec, phases=phases), self.source)

    def sweep(self, alphas=None) -> list:
        """Every alpha (default: the file's) in increasing order, with continuation."""
        return self.study.sweep(self.spec.alphas if alphas is None else list(alphas))

    def solve(self, alpha: float | None = None):
        return self.sweep([self.spec.alphas[0] if alpha is None else alpha])[0]

    def montecarlo(self, solutions=None, samples: int | None = None,
                   seed: int | None = None):
        """(montecarlo.csv, montecarlo_summary.csv) as frames: the draws of `samples` and
        `seed` (default: the file's) replayed through every phase."""
        from ._studies.montecarlo import draw_parameters
        from ._studies.phased_runs import montecarlo_tables

        settings = self.spec.first.montecarlo
        draws = draw_parameters(self.spec.first, settings.samples if samples is None
                                else samples, settings.seed if seed is None else seed)
        return montecarlo_tables(self.study, solutions if solutions is not None else
                                 self.sweep(), draws)

    def closed_loop(self, solutions=None, samples: int | None = None,
                    seed: int | None = None):
        """(closedloop.csv, closedloop_summary.csv, gains.csv) as frames: the draws of
        `samples` and `seed` (default: the file's) tracked by the file's `feedback` law
        through every phase, the Riccati solution carried back through each join."""
        from ._studies.montecarlo import draw_parameters
        from ._studies.phased_runs import closed_loop_frames

        if self.spec.phases[-1].feedback is None:
            raise InputError(self.source, "feedback", "required key is missing: a closed "
                             "loop needs its law, feedback: {law: tvlqr, Q: ..., R: ...}")
        settings = self.spec.first.montecarlo
        draws = draw_parameters(self.spec.first, settings.samples if samples is None
                                else samples, settings.seed if seed is None else seed)
        table, summary, gains, _ = closed_loop_frames(
            self.study, solutions if solutions is not None else self.sweep(), draws)
        return table, summary, gains

    def run(self, out: str | Path | None = None, *, montecarlo: bool = False,
            command: str | None = None, progress: Reporter | None = None, force: bool = False,
            plots: bool = True, allow_other_files: bool = False, **ignored):
        """`cdoc sweep` (`montecarlo=True`: `cdoc montecarlo`) of the phased problem."""
        from ._studies.phased_runs import run_phased
        from ._studies.runs import RunOptions

        command = command or ("montecarlo" if montecarlo else "sweep")
        return run_phased(self.study, None if out is None else Path(out),
                          RunOptions().results_root,
                          command, montecarlo, progress, force=force,
                          allow_other_files=allow_other_files, plots=plots)


def load_batch(config: str | Path, **overrides) -> Batch:
    """A run configuration and every problem it names, resolved (nothing is run), with
    optional overrides for every problem (those of `load`) over the configuration's."""
    from ._model.phases import PhasedSpec
    from ._studies.batch import load_batch as read

    settings, specs = read(config, Overrides(**overrides))
    return Batch(Path(config), Path(settings.out), settings.jobs, settings.plots,
                 [PhasedProblem(spec, source) if isinstance(spec, PhasedSpec) else
                  Problem(spec, source) for spec, source in specs])


def run_batch(batch: Batch, out: str | Path | None = None, *,
              progress: Reporter | None = None, on_problem=None, **options) -> list[Run]:
    """`cdoc batch`: every problem's sweep, Monte-Carlo and figures in <out>/<name>/, then
    batch_summary.csv and report.md in `out` (default: the configuration's). Every problem
    is built, and its guess checked, before anything is written. `on_problem(run)` is
    called as each problem's numbers are written; its figures and final run.yaml follow
    (drawn while the next problem is solved), so that run's `written` does not list them
    yet; the returned runs do."""
    from ._studies.runs import run_batch as run

    options = {"jobs": batch.jobs, "plots": batch.plots, **options}
    studies = [problem.study for problem in batch.problems]
    by_study = {id(problem.study): problem for problem in batch.problems}

    def finished(outcome) -> None:
        if on_problem is not None:
            on_problem(Run.of(by_study[id(outcome.study)], outcome))

    outcomes = run(studies, _run_options(out if out is not None else batch.out, options),
                   progress, finished, title=f"cdoc batch {batch.config.name}")
    return [Run.of(by_study[id(o.study)], o) for o in outcomes]


def diff(results: str | Path, baseline: str | Path, rtol: float = 1e-6,
         atol: float = 1e-12) -> Diff:
    """Every table of two results (or batch) folders compared column by column, timing
    columns left out: what moved beyond atol + rtol |old|."""
    from ._outputs.regression import compare_folders
    from .safefs import UnsafePath

    for name, folder in (("results", results), ("baseline", baseline)):
        if not isinstance(folder, (str, Path)):
            raise TypeError(f"diff: {name} must be a folder path, not "
                            f"{type(folder).__name__}")
        if not Path(folder).is_dir():
            raise ValueError(f"diff: {name}: no such folder: {folder}")
    for name, value in (("rtol", rtol), ("atol", atol)):
        _require_number(f"diff: {name}", value, minimum=0.0)
    try:
        found = compare_folders(Path(results), Path(baseline), float(rtol), float(atol))
    except (UnsafePath, OSError) as error:
        raise ValueError(f"diff: {error}") from None
    return Diff(found.moved, found.compared, found.total)


def _require_number(name: str, value, minimum: float | None = None,
                    above: float | None = None) -> float:
    """`value` as a float, or TypeError / ValueError naming the argument."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number, not {type(value).__name__}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, not {value}")
    if minimum is not None and value < minimum:
        raise ValueError(f"{name} must be >= {minimum:g}, not {value:g}")
    if above is not None and value <= above:
        raise ValueError(f"{name} must be > {above:g}, not {value:g}")
    return value


def _require_int(name: str, value, minimum: int, maximum: int | None = None) -> int:
    """`value` as an int, or TypeError / ValueError naming the argument."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer, not {type(value).__name__}")
    value = int(value)
    if value < minimum or (maximum is not None and value > maximum):
        bound = f"between {minimum} and {maximum:,}" if maximum is not None else \
            f">= {minimum}"
        raise ValueError(f"{name} must be {bound}, not {value}")
    return value


def schema() -> dict:
    """The JSON Schema of the problem file (docs/problem.schema.json)."""
    from ._model.schema import json_schema

    return json_schema()


def methods(problem: Problem | None = None) -> list[str]:
    """The desensitization methods: all of them, or those that take `problem` (a free
    final time takes costate only; feedback needs the file's feedback block)."""
    from ._model.formulations import METHODS

    return [name for name, method in METHODS.items()
            if problem is None or ((method.free_time or not problem.free_time) and
                                   (name != "feedback" or problem.spec.feedback is not None))]


def reach_scheduler(address: str) -> str | None:
    """Why the dask.distributed scheduler at `address` cannot be used, or None when it
    answers (asked before any work, under a deadline)."""
    from ._studies.montecarlo import reach_scheduler as reach

    return reach(address)

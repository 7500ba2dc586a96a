"""cdoc's Python API: the studies of the command line, in memory, for notebooks and scripts.

    import cdoc_cli as cdoc

    problem = cdoc.load("problems/zermelo.yaml", segments=10)  # a path or a dict
    sweep = problem.sweep([0, 100, 10000])       # .table: sweep.csv as a DataFrame
    spread = problem.montecarlo(sweep, samples=200)
    spread.summary                               # montecarlo_summary.csv
    spread.save_figures("figures")               # the PNGs a run writes

Every result holds pandas DataFrames with the columns of the CSV files (README, Outputs;
docs/problem-format.md) and the solved alphas (`solutions`). Nothing is written unless
asked (`save_figures`); the command line writes results folders with the same numbers.
Bad input raises `cdoc_cli.InputError` naming the source and the YAML path.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError
from .spec import Overrides, ProblemSpec, load_spec, parse_spec, resolve

__all__ = ["CheckResult", "InputError", "MonteCarloResult", "Problem", "SweepResult", "load"]


def load(source: str | Path | dict, **overrides) -> Problem:
    """A problem from a file path or from the dict a YAML file would give, with optional
    overrides of the file's values: alpha (a list), segments, degree, samples, seed,
    tolerance, refine."""
    if isinstance(source, dict):
        name = "<dict>"
        spec = parse_spec(source, name)
    else:
        name = str(source)
        spec = load_spec(source)
    return Problem(resolve(spec, Overrides(**overrides), name), name)


@dataclass
class SweepResult:
    """Solved alphas: `table` (sweep.csv) and `trajectories` (trajectory.csv)."""

    problem: Problem
    solutions: list
    table: object  # pandas DataFrame
    trajectories: object

    @property
    def solved(self) -> bool:
        """Every alpha solved (accurate to the tolerance and checked)."""
        return all(s.solved for s in self.solutions)

    def save_figures(self, folder: str | Path) -> list[Path]:
        """The trajectory figures (trajectories, mu^2, controls, summary) as PNGs."""
        return _figures(self.problem, folder, self.trajectories)


@dataclass
class MonteCarloResult:
    """Each solved control replayed on the draws: `table` (montecarlo.csv) and `summary`
    (montecarlo_summary.csv); `draws` (l, samples)."""

    sweep: SweepResult
    table: object
    summary: object
    draws: np.ndarray = field(repr=False)

    def save_figures(self, folder: str | Path) -> list[Path]:
        """The figures of a Monte-Carlo run (with the spread and the trade-off) as PNGs."""
        return _figures(self.sweep.problem, folder, self.sweep.trajectories, self.table,
                        self.summary)


@dataclass
class CheckResult:
    """`cdoc check`: co-states against finite differences of the replayed cost-to-go;
    `table` (check.csv), `passed` when every row is within `tolerance`."""

    table: object
    tolerance: float

    @property
    def passed(self) -> bool:
        return bool(self.table["passed"].all())


class Problem:
    """A loaded problem: its spec, built once (the NLP included) on first use."""

    def __init__(self, spec: ProblemSpec, source: str = "<dict>"):
        self.spec, self.source = spec, source
        self._study = None

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def study(self):
        """The internal Study (private: its interface may change)."""
        if self._study is None:
            from .study import Study

            self._study = Study(self.spec, self.source)
        return self._study

    def describe(self) -> str:
        """What `cdoc show` prints: the augmented problem in the file's notation."""
        from .describe import describe

        return describe(self.study.augmented, self.study.mesh, self.spec.alphas)

    def solve(self, alpha: float | None = None) -> SweepResult:
        """One alpha (default: the file's first)."""
        return self.sweep([self.spec.alphas[0] if alpha is None else alpha])

    def sweep(self, alphas=None) -> SweepResult:
        """Every alpha (default: the file's) in increasing order, with continuation."""
        from .tables import sweep_frame, trajectory_frame

        alphas = self.spec.alphas if alphas is None else [float(a) for a in alphas]
        if any(not np.isfinite(a) or a < 0 for a in alphas):
            raise InputError(self.source, "desensitize.alpha", "alphas must be finite and "
                             ">= 0")
        study = self.study
        solutions = study.sweep(alphas)
        return SweepResult(self, solutions, sweep_frame(study, solutions).to_frame(),
                           trajectory_frame(study, solutions).to_frame())

    def montecarlo(self, sweep: SweepResult | None = None, samples: int | None = None,
                   seed: int | None = None, jobs: int = 1) -> MonteCarloResult:
        """Replay the solved controls of `sweep` (default: the file's sweep) on `samples`
        draws from `seed` (default: the file's), on `jobs` local workers."""
        from .study import draw_parameters, montecarlo
        from .tables import montecarlo_frame, montecarlo_summary

        sweep = sweep if sweep is not None else self.sweep()
        settings = self.spec.montecarlo
        draws = draw_parameters(self.spec, settings.samples if samples is None else samples,
                                settings.seed if seed is None else seed)
        result = montecarlo(self.study, sweep.solutions, draws, jobs=jobs)
        return MonteCarloResult(sweep, montecarlo_frame(self.study, result),
                                montecarlo_summary(self.study, sweep.solutions, result), draws)

    def check(self, sweep: SweepResult | None = None, times: int = 5,
              tolerance: float = 1e-3) -> CheckResult:
        """lambda(t) and mu(t) of each solved alpha against central differences of the
        replayed cost-to-go at `times` times in [t0, tf)."""
        from .verify import check_table

        sweep = sweep if sweep is not None else self.sweep()
        return CheckResult(check_table(self.study, sweep.solutions, times, tolerance),
                           tolerance)


def _figures(problem: Problem, folder, trajectories, samples=None, summary=None) -> list[Path]:
    from .plots import plot_study

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    model = problem.study.problem
    return plot_study(lambda name: folder / name, model.title, model.states, model.controls,
                      model.parameters, trajectories, samples, summary)

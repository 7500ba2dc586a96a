"""Alpha sweeps with continuation, and Monte-Carlo replays of the solved controls.

The sweep runs in order of increasing alpha, each solve warm-started from the last
solved one (a failed warm start is retried cold once). It is sequential on purpose: its
results must not depend on the number of workers. Monte-Carlo draws are made up front
from the seed and replayed in fixed-size chunks, so any number of joblib workers gives
the same numbers.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .collocation import Mesh
from .desensitize import augment
from .errors import InputError
from .fastreplay import FastReplayer, choose_substeps, probe_columns
from .model import Model, build_model
from .simulate import Replayer
from .spec import ProblemSpec
from .transcribe import Solution, Transcription

CHUNK = 2000  # draws per replay task

Progress = Callable[[int], None]


class Study:
    """One problem on one mesh: the model, the C-DOC problem and its NLP, built once."""

    def __init__(self, spec: ProblemSpec, source: str | None = None):
        self.spec = spec
        self.model: Model = build_model(spec)
        self.augmented = augment(self.model)
        self.transcription = Transcription(self.augmented)
        problem = self.transcription.check_guess()
        if problem is not None:
            raise InputError(source or spec.name, *problem)

    @property
    def mesh(self) -> Mesh:
        return self.transcription.mesh

    def sweep(self, alphas: Iterable[float], cache=None,
              on_solution: Callable[[list[Solution]], None] | None = None) -> list[Solution]:
        """Solve every alpha in increasing order with continuation; reuse cached ones.

        `cache` has load_solution(alpha) and save_solution(solution); `on_solution` is
        called with the solutions so far after each alpha.
        """
        solutions, previous = [], None
        for alpha in sorted(set(float(a) for a in alphas)):
            solution = cache.load_solution(alpha) if cache is not None else None
            if solution is None:
                solution = self.transcription.solve(alpha, warm=previous)
                if not solution.solved and previous is not None:
                    solution = self.transcription.solve(alpha)  # retry cold once
                if cache is not None:
                    cache.save_solution(solution)
            if solution.solved:
                previous = solution
            solutions.append(solution)
            if on_solution:
                on_solution(solutions)
        return solutions


def draw_parameters(spec: ProblemSpec, samples: int, seed: int) -> np.ndarray:
    """Independent draws per parameter, (l, samples), from one seeded generator."""
    rng = np.random.default_rng(seed)
    draws = []
    for parameter in spec.parameters.values():
        if spec.montecarlo.distribution == "uniform":
            low, high = parameter.range
            draws.append(rng.uniform(low, high, samples))
        else:
            draws.append(rng.normal(parameter.nominal, parameter.std, samples))
    return np.vstack(draws)


@lru_cache(maxsize=8)
def _model_and_mesh(spec_json: str) -> tuple[Model, Mesh]:
    spec = ProblemSpec.model_validate(json.loads(spec_json))
    model = build_model(spec)
    t = spec.transcription
    return model, Mesh(model.t0, model.tf, t.segments, t.degree)


@lru_cache(maxsize=16)
def _replayer(spec_json: str, substeps: int | None):
    model, mesh = _model_and_mesh(spec_json)
    if substeps is None:
        return Replayer(model, mesh)
    return FastReplayer(model, mesh, substeps)


def replay_chunk(spec_json: str, substeps: int | None, U: np.ndarray, P: np.ndarray):
    """Worker task: replay one control on a chunk of parameter draws; (J, x_final).

    `substeps` selects the fast fixed-step replay (see fastreplay); None the adaptive one.
    Each draw is computed alone, so the chunking never changes a number."""
    replayer = _replayer(spec_json, substeps)
    if substeps is None:
        replay = replayer.run(U, P)
        return replay.J, replay.x_final
    return replayer.run(U, P)


@dataclass
class MonteCarlo:
    """Replayed costs and final states of every solved alpha over the same draws."""

    draws: np.ndarray  # (l, S)
    alphas: list[float]
    J: dict[float, np.ndarray]  # alpha -> (S,)
    x_final: dict[float, np.ndarray]  # alpha -> (n, S)
    J_replay_nominal: dict[float, float]
    substeps: dict[float, int | None]  # alpha -> fast replay steps per segment (None: adaptive)


def montecarlo(study: Study, solutions: list[Solution], draws: np.ndarray, jobs: int = 1,
               progress: Progress | None = None) -> MonteCarlo:
    """Replay each solved control on every draw (and once at p0), in parallel chunks."""
    spec_json = study.spec.model_dump_json()
    solved = [s for s in solutions if s.solved]
    nominal = study.model.p0.reshape(-1, 1)
    probes = probe_columns(study.model.p0, draws)
    substeps = {s.alpha: choose_substeps(study.model, study.mesh, s.U, probes)
                for s in solved}
    tasks = []
    for solution in solved:
        tasks.append((solution.alpha, -1, nominal))
        for start in range(0, draws.shape[1], CHUNK):
            tasks.append((solution.alpha, start, draws[:, start:start + CHUNK]))
    controls = {s.alpha: s.U for s in solved}
    results = _run(tasks, controls, substeps, spec_json, jobs, progress)
    J, x_final, J_nominal = {}, {}, {}
    for (alpha, start, _), (costs, finals) in zip(tasks, results):
        if start < 0:
            J_nominal[alpha] = float(costs[0])
            continue
        J.setdefault(alpha, []).append(costs)
        x_final.setdefault(alpha, []).append(finals)
    return MonteCarlo(draws=draws, alphas=[s.alpha for s in solved],
                      J={a: np.concatenate(v) for a, v in J.items()},
                      x_final={a: np.hstack(v) for a, v in x_final.items()},
                      J_replay_nominal=J_nominal, substeps=substeps)


def _run(tasks, controls, substeps, spec_json, jobs, progress):
    if jobs <= 1:
        results = []
        for alpha, _, P in tasks:
            results.append(replay_chunk(spec_json, substeps[alpha], controls[alpha], P))
            if progress:
                progress(P.shape[1])
        return results
    from joblib import Parallel, delayed

    parallel = Parallel(n_jobs=jobs, return_as="generator")
    generator = parallel(delayed(replay_chunk)(spec_json, substeps[alpha], controls[alpha], P)
                         for alpha, _, P in tasks)
    results = []
    for (_, _, P), result in zip(tasks, generator):
        results.append(result)
        if progress:
            progress(P.shape[1])
    return results

"""Shared fixtures: the paper's problems, solved once per test session."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parent.parent
PROBLEMS = ROOT / "problems"
TEST_PROBLEMS = ROOT / "tests" / "problems"
PAPER = ["zermelo", "lqr_b", "lqr_a_stable", "lqr_a_unstable", "lqr_a_marginal"]
LQR = PAPER[1:]


@cache
def study(name: str, segments: int | None = None, degree: int | None = None):
    """The problem's Study, optionally on another mesh (cached per session)."""
    from cdoc_cli._model.spec import Overrides, load_spec, resolve
    from cdoc_cli._studies.study import Study

    path = PROBLEMS / f"{name}.yaml"
    spec = resolve(load_spec(path), Overrides(segments=segments, degree=degree), str(path))
    return Study(spec)


@cache
def sweep(name: str):
    """Every alpha of the problem file, solved with continuation."""
    s = study(name)
    return tuple(s.sweep(s.spec.alphas))


def riccati_cost(a: float, b: float, R1=2.0, R2=2.0, tf=20.0, x0=1.0) -> float:
    """J* = P(0) x0^2 / 2 from the finite-horizon Riccati equation, integrated backwards
    with scipy at tight tolerance (independent of cdoc's collocation)."""
    def rhs(t, P):
        return -(2 * a * P + R1 - P**2 * b**2 / R2)

    P0 = solve_ivp(rhs, (tf, 0.0), [0.0], rtol=1e-13, atol=1e-15, method="DOP853").y[0, -1]
    return 0.5 * P0 * x0**2


def lqr_coefficients(name: str) -> tuple[float, float]:
    spec = study(name).spec
    def value(key):
        return spec.constants[key] if key in spec.constants else spec.parameters[key].nominal
    return value("a"), value("b")


@pytest.fixture(autouse=True, scope="session")
def _private_compile_cache(tmp_path_factory):
    """Compiled replays go to a cache of this test session's, not the user's."""
    import os

    folder = tmp_path_factory.mktemp("compile-cache")
    previous = os.environ.get("CDOC_CACHE_DIR")
    os.environ["CDOC_CACHE_DIR"] = str(folder)
    yield folder
    if previous is None:
        os.environ.pop("CDOC_CACHE_DIR", None)
    else:
        os.environ["CDOC_CACHE_DIR"] = previous


@pytest.fixture
def cli(tmp_path, monkeypatch, capsys):
    """Run `cdoc ARGS` in-process from tmp_path; returns (exit code, stdout, stderr)."""
    from cdoc_cli.cli import main

    monkeypatch.chdir(tmp_path)

    def run(*args):
        monkeypatch.setattr("sys.argv", ["cdoc", *map(str, args)])
        try:
            main()
            code = 0
        except SystemExit as exit_:
            code = exit_.code if isinstance(exit_.code, int) else 1
        out, err = capsys.readouterr()
        return code, out, err

    return run


def relative(a, b):
    return abs(a - b) / max(abs(b), 1e-300)


__all__ = ["np", "study", "sweep", "riccati_cost", "relative"]


def costate_errors(study, solution, t: float, phase: int, h: float = 1e-6):
    """[(lambda or mu from the solve, its central difference of the phased cost-to-go
    replayed from t)] of every state and parameter at t in `phase` (Theorem 1 there)."""
    augmented = study.studies[0].augmented
    n, l = len(augmented.lambda_rows), len(augmented.mu_rows)
    z = solution.phases[phase].states_at(np.array([t]))[:, 0]
    x, p0 = z[:n], study.p0
    pairs = []
    for s in range(n):
        dx = np.zeros(n)
        dx[s] = h
        J = study.cost_to_go(solution, t, np.column_stack([x + dx, x - dx]),
                             np.column_stack([p0, p0]))
        pairs.append((z[augmented.lambda_rows[s]], (J[0] - J[1]) / (2 * h)))
    for q in range(l):
        dp = np.zeros(l)
        dp[q] = h
        J = study.cost_to_go(solution, t, np.column_stack([x, x]),
                             np.column_stack([p0 + dp, p0 - dp]))
        pairs.append((z[augmented.mu_rows[q]], (J[0] - J[1]) / (2 * h)))
    return pairs

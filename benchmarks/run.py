"""cdoc benchmarks: every figure is a ratio against a baseline run in the same process.

    python benchmarks/run.py [--quick]

Prints a table and writes benchmarks/results.csv (metric, value, unit, target, meets).
The baselines are written here from the equations, not through cdoc: a hand-written
CasADi `nlpsol` LGR transcription of the same augmented problem on the same mesh, the
same sweep solved cold, a plain scipy `solve_ivp` loop over the draws, a bare CasADi
script as a whole process, and `--jobs 1`.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
PUBLISHED = ROOT / "problems" / "published"
sys.path.insert(0, str(ROOT))

import cdoc_cli as cdoc  # noqa: E402 - only its public API (docs/python-api.md)
from benchmarks.baseline import baseline, lagrange_at, replay_model, shuttle_model  # noqa: E402

SWEEP_ALPHAS = np.logspace(-1, 4, 20)


def timed(function, repeats: int) -> float:
    """Median wall time of `repeats` calls."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def timed_pair(first, second, repeats: int) -> tuple[float, float]:
    """Median wall times of two functions called alternately (drift hits both alike)."""
    times = ([], [])
    for _ in range(repeats):
        for function, bucket in zip((first, second), times):
            start = time.perf_counter()
            function()
            bucket.append(time.perf_counter() - start)
    return statistics.median(times[0]), statistics.median(times[1])


def problem_path(name: str) -> Path:
    path = ROOT / "problems" / f"{name}.yaml"
    return path if path.exists() else ROOT / "benchmarks" / f"{name}.yaml"  # the large one


def problem(name: str, **overrides) -> cdoc.Problem:
    return cdoc.load(problem_path(name), **overrides)


def replayed_J(result: cdoc.MonteCarloResult, alpha: float) -> np.ndarray:
    table = result.table
    return table.loc[table["alpha"] == alpha, "J"].to_numpy()


# -- the metrics ------------------------------------------------------------------------

def solve_ratio(name: str, repeats: int) -> tuple[float, float, float]:
    ours = problem(name)
    mesh = ours.spec.transcription
    solver, solve = baseline(name, mesh.segments, mesh.degree)
    p0 = ours.nominal
    reference = solve(0.0, p0)
    J_s = ours.solve_nlp(0.0).J_s
    assert abs(float(reference["f"]) - J_s) < 1e-6, (name, float(reference["f"]), J_s)
    t_ours, t_base = timed_pair(lambda: ours.solve_nlp(0.0), lambda: solve(0.0, p0),
                                5 * repeats)
    return t_ours / t_base, t_ours, t_base


def solve_speedup(segments: int, repeats: int) -> tuple[float, float, float, float]:
    """The quadrotor solved on segments x 4 by cdoc (`solve_nlp`: its MUMPS ordering and
    mesh sequencing) against the hand-written transcription with IPOPT's defaults, both
    built beforehand; (baseline/cdoc, cdoc s, baseline s, |J difference|)."""
    ours = problem("quadrotor", segments=segments)
    solver, solve = baseline("quadrotor", segments, 4)
    p0 = ours.nominal
    J_base = float(solve(0.0, p0)["f"])
    J_ours = ours.solve_nlp(0.0).J_s  # builds the coarser meshes' NLPs too
    t_ours, t_base = timed_pair(lambda: ours.solve_nlp(0.0), lambda: solve(0.0, p0), repeats)
    return t_base / t_ours, t_ours, t_base, abs(J_ours - J_base)


def numpy_rk4_zermelo(control, draws: np.ndarray, steps: int) -> np.ndarray:
    """What a user writes instead of cdoc's replay: classical RK4 in numpy, vectorised over
    the draws, `steps` a segment, the control polynomial (and its cos and sin) evaluated
    once per stage time, as no draw changes it. Zermelo: x1' = cos u + p x2, x2' = sin u,
    J = -x1(tf)."""
    p = draws[0]
    x1, x2 = np.zeros(p.size), np.zeros(p.size)
    for k in range(len(control.breakpoints) - 1):
        values, points, start, width = control.segment(k)
        h = width / steps
        for i in range(steps):
            s = (i + np.array([0.0, 0.5, 1.0])) / steps
            u = np.array([values[0] @ lagrange_at(points, si) for si in s])
            c, n = np.cos(u), np.sin(u)
            k1 = c[0] + p * x2
            k2 = c[1] + p * (x2 + 0.5 * h * n[0])
            k3 = c[1] + p * (x2 + 0.5 * h * n[1])
            k4 = c[2] + p * (x2 + h * n[1])
            x1 = x1 + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            x2 = x2 + h / 6 * (n[0] + 4 * n[1] + n[2])
    return -x1


def montecarlo_rate(samples: int, compile_cache: str | None):
    """Zermelo's whole `montecarlo` call, one worker, on `samples` draws (step choice and
    tables included), against numpy_rk4_zermelo on the same draws with the fewest steps
    that agree with DOP853 (rtol 1e-12) to 1e-10 on 40 of them, both timed after a first
    run. Returns (cdoc draws/s, baseline draws/s, baseline steps a segment, largest
    difference between the two on all draws)."""
    ours = problem("zermelo")
    solved = ours.sweep([0.0])
    control = solved.solutions[0].control
    call = lambda: ours.montecarlo(solved, samples=samples, seed=0,  # noqa: E731
                                   compile_cache=compile_cache)
    result = call()
    draws = result.draws
    reference = scipy_loop("zermelo", control, draws[:, :40], 1e-12, 1e-14)
    steps = 1
    while np.max(np.abs(numpy_rk4_zermelo(control, draws[:, :40], steps) - reference)) > \
            1e-10 * max(1.0, np.max(np.abs(reference))):
        steps *= 2
    t_ours, t_base = timed_pair(call, lambda: numpy_rk4_zermelo(control, draws, steps), 3)
    difference = np.max(np.abs(replayed_J(result, 0.0) - numpy_rk4_zermelo(control, draws,
                                                                            steps)))
    return samples / t_ours, samples / t_base, steps, difference


def figures_share(repeats: int) -> tuple[float, float, float]:
    """`cdoc batch configs/paper.yaml` as whole processes, with its figures and with
    --no-plots, alternated, with Python's bytecode cache on (as process_ratio): the share
    of the run that waiting for figures adds, (1 - without/with, s with, s without)."""
    import os

    config = ROOT / "configs" / "paper.yaml"
    environment = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    with tempfile.TemporaryDirectory() as folder:
        def batch(*extra, out):
            subprocess.run([sys.executable, "-m", "cdoc_cli", "batch", str(config), "--out",
                            str(Path(folder) / out), "--force", *extra], check=True,
                           capture_output=True, env=environment)

        batch(out="warm")  # the bytecode, compile and file caches
        t_with, t_without = timed_pair(lambda: batch(out="with"),
                                       lambda: batch("--no-plots", out="without"), repeats)
    return 1 - t_without / t_with, t_with, t_without


def nlp_functions_share(name: str) -> float:
    """The fraction of one solve that IPOPT spends in the NLP's functions (objective,
    constraints and their derivatives, CasADi's timing statistics), the median of 3:
    all that compiling those functions could speed up."""
    ours = problem(name)
    ours.solve_nlp(0.0)
    shares = []
    for _ in range(3):
        solution = ours.solve_nlp(0.0)
        shares.append(solution.functions_s / solution.solve_s)
    return statistics.median(shares)


def warm_speedup(name: str, repeats: int) -> tuple[float, float, float]:
    """The continuation against the same alphas solved cold, each with the same error
    estimate, refinement and replay check (sweep(warm=False))."""
    ours = problem(name)
    t_warm, t_cold = timed_pair(lambda: ours.sweep(SWEEP_ALPHAS),
                                lambda: ours.sweep(SWEEP_ALPHAS, warm=False), repeats)
    return t_cold / t_warm, t_warm, t_cold


def refinement_cost(path: Path, alpha: float, repeats: int) -> tuple[float, float, float, str]:
    """A solve that refines its mesh from the file's, against one solve on the final mesh
    it reaches; both built anew (NLP builds included), both estimated and checked."""
    base = cdoc.load(path, alpha=[alpha])
    start, final = base.mesh, base.solve(alpha).mesh
    t_refined, t_direct = timed_pair(lambda: base.on_mesh(start).solve(alpha),
                                     lambda: base.on_mesh(final).solve(alpha), repeats)
    return t_refined / t_direct, t_refined, t_direct, final.describe()


def scipy_loop(name: str, control, draws: np.ndarray, rtol: float, atol: float):
    """One solve_ivp per draw over each segment, the hand-written model of
    benchmarks/baseline.py, the solved control's polynomials evaluated in Python."""
    from scipy.integrate import solve_ivp

    rates, phi, x0 = replay_model(name)
    segments = [control.segment(k) for k in range(len(control.breakpoints) - 1)]
    costs = []
    for q in draws.T:
        y = np.concatenate([x0, [0.0]])
        for values, points, start, width in segments:
            def rhs(t, y, values=values, points=points, start=start, width=width, q=q):
                u = values @ lagrange_at(points, (t - start) / width)
                return rates(y[:-1], u, q)

            y = solve_ivp(rhs, (start, start + width), y, rtol=rtol, atol=atol,
                          method="DOP853").y[:, -1]
        costs.append(float(phi(y[:-1], q)) + y[-1])
    return np.array(costs)


def montecarlo_throughput(name: str, samples: int, baseline_samples: int):
    ours = problem(name)
    solved = ours.sweep([0.0])
    start = time.perf_counter()
    result = ours.montecarlo(solved, samples=samples, seed=0)
    t_ours = time.perf_counter() - start
    start = time.perf_counter()
    reference = scipy_loop(name, solved.solutions[0].control,
                           result.draws[:, :baseline_samples], 1e-10, 1e-12)
    t_base = time.perf_counter() - start
    difference = np.max(np.abs(replayed_J(result, 0.0)[:baseline_samples] - reference))
    assert difference < 1e-8 * max(1.0, np.max(np.abs(reference))), difference
    rate, theirs = samples / t_ours, baseline_samples / t_base
    return rate / theirs, rate, theirs, t_ours


def compiled_throughput(name: str, samples: int):
    """Draws per second of a one-worker Monte-Carlo (step choice and tables included),
    compiled (solver.compile: always) against interpreted, on the same control and draws;
    the compile (with the first load) is timed on its own. Returns (compiled/interpreted,
    compiled draws/s, compile s), or None without a C compiler."""
    import shutil

    import yaml

    data = yaml.safe_load(problem_path(name).read_text())
    data.setdefault("solver", {})["compile"] = "always"
    ours = cdoc.load(data)
    solved = ours.sweep([0.0])
    replay = lambda cache=None: ours.montecarlo(solved, samples=samples, seed=0,  # noqa: E731
                                                compile_cache=cache)
    reference = replayed_J(replay(), 0.0)
    t_interpreted = timed(replay, 3)
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        first = replay(folder)
        t_first = time.perf_counter() - start
        if "compiled" not in first.replay[0.0]:
            if not any(shutil.which(cc) for cc in ("cc", "gcc", "clang")):
                return None
            raise AssertionError(f"not compiled: {first.notes}")
        t_compiled = timed(lambda: replay(folder), 3)
        t_compile = t_first - t_compiled  # the first run compiles, the others load
        assert np.allclose(replayed_J(replay(folder), 0.0), reference, rtol=1e-12, atol=0)
    return t_interpreted / t_compiled, samples / t_compiled, t_compile


def scipy_stopped_shuttle(control, draws: np.ndarray, rtol: float, atol: float):
    """What a user writes instead of cdoc's replay of the shuttle entry: solve_ivp per
    segment with the stop as a terminal event, u(tf) held past tf until it is met."""
    from scipy.integrate import solve_ivp

    rates, stop, x0 = shuttle_model()
    segments = [control.segment(k) for k in range(len(control.breakpoints) - 1)]
    held = segments[-1][0][:, -1]  # the last Radau point is the segment's end
    end = segments[-1][2] + segments[-1][3]
    event = lambda t, y, *args: stop(y)  # noqa: E731
    event.terminal, event.direction = True, -1
    thetas = []
    for q in draws.T:
        y = x0
        for values, points, start, width in segments + [(None, None, end, end)]:
            def rhs(t, y, values=values, points=points, start=start, width=width, q=q):
                u = held if values is None else values @ lagrange_at(points, (t - start) / width)
                return rates(y, u, q)

            result = solve_ivp(rhs, (start, start + width), y, rtol=rtol, atol=atol,
                               method="DOP853", events=event)
            y = result.y[:, -1] if not result.t_events[0].size else result.y_events[0][0]
            if result.t_events[0].size:
                break
        thetas.append(y[2])
    return -np.array(thetas)


def stopped_throughput(samples: int, baseline_samples: int):
    """Draws per second of the shuttle entry's Monte-Carlo (one worker, compiled, step
    choice included; the compile is the first run's and not counted) against the scipy
    loop above; (ratio, ours, theirs, draws past the nominal tf, draws not ok)."""
    with tempfile.TemporaryDirectory() as folder:
        written = Path(folder) / "shuttle_reentry.yaml"
        written.write_text((PUBLISHED / "shuttle_reentry.yaml").read_text()
                           + "solver: {compile: always}\n")
        ours = cdoc.load(written)
        solved = ours.sweep([0.0])
        ours.montecarlo(solved, samples=samples, seed=0, compile_cache=folder)
        start = time.perf_counter()
        result = ours.montecarlo(solved, samples=samples, seed=0, compile_cache=folder)
        t_ours = time.perf_counter() - start
    assert "compiled" in result.replay[0.0], result.notes
    start = time.perf_counter()
    reference = scipy_stopped_shuttle(solved.solutions[0].control,
                                      result.draws[:, :baseline_samples], 1e-10, 1e-12)
    t_base = time.perf_counter() - start
    difference = np.max(np.abs(replayed_J(result, 0.0)[:baseline_samples] - reference))
    assert difference < 1e-8, difference
    late = int(np.sum(result.table["tf"] > solved.solutions[0].tf))
    failed = int(np.sum(result.table["status"] != "ok"))
    rate, theirs = samples / t_ours, baseline_samples / t_base
    return rate / theirs, rate, theirs, late, failed


def sweep_slope(name: str, counts: list[int]) -> tuple[float, list]:
    """Log-log slope of a whole `cdoc sweep` (solves, tables rewritten after each alpha,
    no figures) against the number of alphas: 1 is linear, nothing is redone per alpha."""
    points = []
    with tempfile.TemporaryDirectory() as folder:
        for count in counts:
            def whole_run(count=count):  # a new load and build each time, as the command
                cdoc.load(problem_path(name), alpha=list(np.logspace(-1, 4, count))).run(
                    Path(folder) / str(count), force=True, plots=False)

            whole_run()  # warms every cache
            points.append((count, timed(whole_run, 3)))
    counts_, times = zip(*points)
    return float(np.polyfit(np.log(counts_), np.log(times), 1)[0]), points


def slope(name: str, degree: int, segment_counts: list[int]) -> tuple[float, list]:
    points = []
    for segments in segment_counts:
        ours = problem(name, segments=segments, degree=degree)
        ours.solve_nlp(0.0)  # builds the NLP
        solve_time = timed(lambda ours=ours: ours.solve_nlp(0.0), 3)
        points.append((segments * degree, solve_time))
    nodes, times = zip(*points)
    fitted = np.polyfit(np.log(nodes), np.log(times), 1)[0]
    return float(fitted), points


# What a user would write instead: casadi, numpy and the hand-written transcription of
# benchmarks/baseline.py, which imports nothing of cdoc.
BARE_SCRIPT = """
import sys
sys.path.insert(0, {root!r})
from benchmarks.baseline import baseline
assert not any(name.startswith("cdoc_cli") for name in sys.modules)
solver, solve = baseline("zermelo", 20, 4)
result = solve(0.0, 10.0)
print(float(result["f"]))
"""


def process_ratio(repeats: int) -> tuple[float, float, float]:
    """Both processes with Python's bytecode cache on, as an installed package runs (an
    editable install under PYTHONDONTWRITEBYTECODE would compile cdoc's source every
    time); the first run of each writes it."""
    import os

    problem = ROOT / "problems" / "zermelo.yaml"
    environment = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}

    def run(command):
        subprocess.run(command, check=True, capture_output=True, env=environment)

    with tempfile.TemporaryDirectory() as folder:
        cdoc = [sys.executable, "-m", "cdoc_cli", "solve", str(problem), "--out",
                str(Path(folder) / "out")]
        bare = [sys.executable, "-c", BARE_SCRIPT.format(root=str(ROOT))]
        run(cdoc)  # warms the file and bytecode caches
        run(bare)
        t_cdoc, t_bare = timed_pair(lambda: run(cdoc + ["--force"]), lambda: run(bare),
                                    repeats)
    return t_cdoc / t_bare, t_cdoc, t_bare


def jobs_speedup(name: str, samples: int) -> tuple[float, float, float]:
    ours = problem(name)
    solved = ours.sweep(SWEEP_ALPHAS)
    start = time.perf_counter()
    one = ours.montecarlo(solved, samples=samples, seed=0, jobs=1)
    t_one = time.perf_counter() - start
    start = time.perf_counter()
    two = ours.montecarlo(solved, samples=samples, seed=0, jobs=2)
    t_two = time.perf_counter() - start
    assert one.table["J"].equals(two.table["J"])
    return t_one / t_two, t_one, t_two


def shuttle_radius_iterations() -> tuple[float, int, int]:
    """(IPOPT iterations of the shuttle entry written with its radius in feet over those
    of the form scaled by hand, both scaled automatically; the two counts)."""
    def iterations(name):
        path = ROOT / "tests" / "problems" / f"{name}.yaml"
        return cdoc.load(path).sweep([0.0]).solutions[0].iterations

    radius, by_hand = iterations("shuttle_reentry_radius"), iterations("shuttle_reentry_scaled")
    return radius / by_hand, radius, by_hand


def scaling_iterations() -> tuple[float, int, int, str]:
    """(IPOPT iterations of orbit raising in km over those of its nondimensional form,
    both scaled; the two counts; how the km form as written (scaling: none) ends)."""
    def solved(name, scaling):
        problem = cdoc.load(PUBLISHED / f"{name}.yaml", scaling=scaling)
        return problem.sweep([0.0]).solutions[0]

    unit, km = solved("orbit_raising", "auto"), solved("orbit_raising_km", "auto")
    written = solved("orbit_raising_km", "none")
    return (km.iterations / unit.iterations, km.iterations, unit.iterations,
            f"{written.status} after {written.iterations}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats and draws")
    args = parser.parse_args()
    repeats = 3 if args.quick else 7
    rows = []

    def add(metric, value, unit, target, meets, note=""):
        rows.append({"metric": metric, "value": f"{value:.4g}", "unit": unit,
                     "target": target, "meets": str(bool(meets)).lower()})
        print(f"{metric:38s} {value:10.4g} {unit:14s} target {target:10s} "
              f"{'ok' if meets else 'MISSED'}  {note}", flush=True)

    for name in ["zermelo", "lqr_a_stable"]:
        ratio, ours, base = solve_ratio(name, repeats)
        add(f"solve_ratio_{name}", ratio, "cdoc/baseline", "<= 1.1", ratio <= 1.1,
            f"{ours * 1e3:.1f} ms vs {base * 1e3:.1f} ms")
    for segments, target in [(100, 2), (400, 5)]:
        speedup, ours, base, difference = solve_speedup(segments, 3 if segments < 400 else 1)
        add(f"solve_speedup_quadrotor_{segments}x4", speedup, "baseline/cdoc", f">= {target}",
            speedup >= target and difference <= 1e-8,
            f"{ours:.2f} s vs {base:.2f} s, J differs by {difference:.1e}")
    share, with_figures, without = figures_share(2 if args.quick else 3)
    add("figures_share_paper_batch", share, "of the run", "<= 0.25", share <= 0.25,
        f"{with_figures:.1f} s with figures vs {without:.1f} s --no-plots")
    with tempfile.TemporaryDirectory() as cache:
        for label, folder in [("interpreted", None), ("compiled", cache)]:
            rate, theirs, steps, difference = montecarlo_rate(100000, folder)
            add(f"montecarlo_1e5_draws_per_s_zermelo_{label}", rate, "draws/s", ">= 100000",
                rate >= 100000 and difference <= 1e-10,
                f"numpy RK4 baseline ({steps} steps a segment): {theirs:.0f} draws/s, "
                f"{rate / theirs:.2f}x; J differs by {difference:.1e}")
    for name in ["zermelo", "quadrotor"]:
        share = nlp_functions_share(name)
        add(f"nlp_functions_share_{name}", share, "of a solve", "(shown)", True,
            f"IPOPT's own linear algebra is the rest: a compiled NLP could make a solve at "
            f"most {1 / (1 - share):.2f}x faster")
    for name in ["zermelo", "lqr_a_stable"]:
        ratio, warm, cold = warm_speedup(name, 2 * repeats + 1)
        add(f"warm_sweep_speedup_{name}", ratio, "cold/warm", ">= 2", ratio >= 2,
            f"20 alpha: {warm:.3f} s warm vs {cold:.3f} s cold")
    for name in ["zermelo", "lqr_a_stable"]:
        ratio, ours, theirs, seconds = montecarlo_throughput(name, 10000, 40)
        add(f"montecarlo_throughput_ratio_{name}", ratio, "cdoc/scipy", ">= 20", ratio >= 20,
            f"{ours:.0f} vs {theirs:.1f} draws/s (scipy on 40 draws)")
        if name == "zermelo":
            add("montecarlo_10000_draws_zermelo", seconds, "s", "< 2", seconds < 2,
                "one alpha, jobs 1, step choice included")
    measured = compiled_throughput("zermelo", 20000)
    if measured is None:
        print("montecarlo_compiled_zermelo: no C compiler on this machine, not measured")
    else:
        speedup, rate, t_compile = measured
        add("montecarlo_compiled_draws_per_s_zermelo", rate, "draws/s", ">= 30000",
            rate >= 30000, f"one worker, compiled in {t_compile:.2f} s (not counted)")
        add("montecarlo_compiled_speedup_zermelo", speedup, "compiled/interp", "(shown)",
            True, "the same fast replay, interpreted CasADi VM against C")
    measured = compiled_throughput("quadrotor", 2000 if args.quick else 10000)
    if measured is not None:
        speedup, rate, t_compile = measured
        add("montecarlo_compiled_speedup_quadrotor", speedup, "compiled/interp", ">= 3",
            speedup >= 3, f"{rate:.0f} draws/s compiled, step choice included; compiled "
            f"in {t_compile:.2f} s (not counted)")
    counts = [20, 40, 80, 160] if args.quick else [20, 40, 80, 160, 320]
    for name in ["zermelo", "lqr_a_stable"]:
        fitted, points = slope(name, 4, counts)
        add(f"solve_time_slope_{name}", fitted, "log-log", "<= 1.3", fitted <= 1.3,
            " ".join(f"{n}:{t * 1e3:.0f}ms" for n, t in points))
    # The target (issue 11) is for the paper's problems; of those only lqr_b at alpha 1000
    # refines from its file's mesh. The published ones are shown for information: the
    # hanging chain's cost is its first solve from the guess (about 1900 IPOPT
    # iterations on 20 x 4), not the refinement.
    for path, alpha, target in [(ROOT / "problems" / "lqr_b.yaml", 1000.0, 2.5),
                                (PUBLISHED / "bryson_denham.yaml", 0.0, None),
                                (PUBLISHED / "hanging_chain.yaml", 0.0, None)]:
        ratio, refined, direct, mesh = refinement_cost(path, alpha, repeats)
        add(f"refinement_cost_{path.stem}", ratio, "refined/final",
            f"<= {target}" if target else "(shown)", target is None or ratio <= target,
            f"{refined:.2f} s vs {direct:.2f} s on {mesh}")
    ratio, km, unit, written = scaling_iterations()
    add("scaling_iterations_orbit_raising_km", ratio, "km/nondim", "<= 2", ratio <= 2,
        f"{km} vs {unit} IPOPT iterations; as written (scaling: none): {written}")
    ratio, radius, by_hand = shuttle_radius_iterations()
    add("scaling_iterations_shuttle_radius", ratio, "radius/by hand", "<= 2", ratio <= 2,
        f"{radius} vs {by_hand} IPOPT iterations (radius in ft against h, v, t scaled)")
    ratio, rate, theirs, late, failed = stopped_throughput(2000 if args.quick else 20000, 10)
    add("montecarlo_draws_per_s_shuttle_stop", rate, "draws/s", ">= 1000", rate >= 1000,
        f"compiled, one worker; scipy events loop {theirs:.1f} draws/s ({ratio:.0f}x); "
        f"{late} draws stop after the nominal tf, {failed} not ok")
    fitted, points = sweep_slope("zermelo", [10, 20, 40])
    add("sweep_time_slope_alphas_zermelo", fitted, "log-log", "<= 1.1", fitted <= 1.1,
        " ".join(f"{n}:{t:.2f}s" for n, t in points))
    ratio, t_cdoc, t_bare = process_ratio(repeats)
    add("process_ratio_solve_zermelo", ratio, "cdoc/bare", "<= 2", ratio <= 2,
        f"{t_cdoc:.2f} s vs {t_bare:.2f} s")
    ratio, one, two = jobs_speedup("zermelo", 2000 if args.quick else 10000)
    add("jobs2_speedup_montecarlo_zermelo", ratio, "jobs1/jobs2", ">= 1.6", ratio >= 1.6,
        f"20 alpha: {one:.2f} s vs {two:.2f} s")

    with open(ROOT / "benchmarks" / "results.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=["metric", "value", "unit", "target",
                                                    "meets"])
        writer.writeheader()
        writer.writerows(rows)
    print(f"wrote {ROOT / 'benchmarks' / 'results.csv'}")


if __name__ == "__main__":
    main()

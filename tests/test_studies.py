"""Sweeps and Monte-Carlo: dispersion against first-order theory and the paper's trends."""

import numpy as np
import pandas as pd
import pytest
from conftest import LQR, PROBLEMS, ROOT, study, sweep
from PIL import Image

from cdoc_cli._studies.montecarlo import draw_parameters, montecarlo


@pytest.fixture(scope="module")
def replays():
    """Monte-Carlo of every paper problem, 100 draws, every alpha of its file."""
    result = {}
    for name in ["zermelo", *LQR]:
        s = study(name)
        draws = draw_parameters(s.spec, 100, 0)
        result[name] = (s, sweep(name), montecarlo(s, list(sweep(name)), draws))
    return result


def test_zermelo_spread_is_mu0_times_spread_of_p(replays):
    # x1(tf) is affine in p for a fixed control, so std J = |mu_p(t0)| std p exactly.
    s, solutions, mc = replays["zermelo"]
    std_p = np.std(mc.draws[0], ddof=1)
    for solution in solutions:
        costs = mc.J[solution.alpha]
        mu0 = solution.mu0[0]
        assert np.std(costs, ddof=1) == pytest.approx(abs(mu0) * std_p, rel=1e-3)
        assert mc.J_replay_nominal[solution.alpha] == pytest.approx(solution.J, abs=1e-6)


@pytest.mark.parametrize("name", ["zermelo", *LQR])
def test_spread_falls_and_nominal_cost_rises_with_alpha(replays, name):
    _, solutions, mc = replays[name]
    alphas = [s.alpha for s in solutions]
    assert alphas == sorted(alphas) and len(alphas) >= 2
    std = [np.std(mc.J[a], ddof=1) for a in alphas]
    width = [np.ptp(mc.J[a]) for a in alphas]
    nominal = [s.J for s in solutions]
    assert all(b < a for a, b in zip(std, std[1:])), std
    assert all(b < a for a, b in zip(width, width[1:])), width
    assert all(b > a for a, b in zip(nominal, nominal[1:])), nominal


def test_lqr_b_desensitized_spread_is_four_times_smaller(replays):
    _, solutions, mc = replays["lqr_b"]
    std = {s.alpha: np.std(mc.J[s.alpha], ddof=1) for s in solutions}
    assert std[0.0] / std[1000.0] >= 4


def test_draws_are_reproducible_and_follow_the_file():
    s = study("zermelo")
    a, b = draw_parameters(s.spec, 1000, 3), draw_parameters(s.spec, 1000, 3)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, draw_parameters(s.spec, 1000, 4))
    assert a.min() >= 9.0 and a.max() <= 11.0
    assert np.mean(a) == pytest.approx(10.0, abs=0.1)


def test_jobs_do_not_change_results(cli, tmp_path):
    args = ["montecarlo", PROBLEMS / "zermelo.yaml", "--alpha", "0,100", "--samples", "1200",
            "--no-plots"]
    assert cli(*args, "--jobs", "1", "--out", tmp_path / "one")[0] == 0
    assert cli(*args, "--jobs", "2", "--out", tmp_path / "two")[0] == 0
    for name in ["montecarlo.csv", "montecarlo_summary.csv", "trajectory.csv"]:
        one = (tmp_path / "one" / name).read_bytes()
        assert one == (tmp_path / "two" / name).read_bytes(), name
    sweep_one = pd.read_csv(tmp_path / "one" / "sweep.csv").drop(columns="solve_s")
    sweep_two = pd.read_csv(tmp_path / "two" / "sweep.csv").drop(columns="solve_s")
    pd.testing.assert_frame_equal(sweep_one, sweep_two)


def test_smoke_batch_outputs(cli, tmp_path):
    code, out, err = cli("batch", ROOT / "configs" / "smoke.yaml", "--out", tmp_path / "smoke")
    assert code == 0, err
    summary = pd.read_csv(tmp_path / "smoke" / "batch_summary.csv")
    assert summary.problem.tolist() == ["zermelo"] * 3 + ["lqr_b"] * 2
    assert (summary.status == "solved").all()
    for problem, alphas, states, parameters in [("zermelo", 3, ["x1", "x2"], ["p"]),
                                                ("lqr_b", 2, ["x"], ["b"])]:
        folder = tmp_path / "smoke" / problem
        sweep_table = pd.read_csv(folder / "sweep.csv")
        assert len(sweep_table) == alphas
        assert list(sweep_table.columns[:5]) == ["alpha", "status", "J", "J_s", "sensitivity"]
        samples = pd.read_csv(folder / "montecarlo.csv")
        assert list(samples.columns) == ["alpha", "sample", *parameters, "J",
                                         *[f"{s}_final" for s in states], "status"]
        assert (samples.status == "ok").all()
        assert len(samples) == alphas * 40
        mc = pd.read_csv(folder / "montecarlo_summary.csv")
        assert list(mc.columns[:9]) == ["alpha", "samples", "J_nominal", "J_mean", "J_std",
                                        "J_min", "J_max", "J_p05", "J_p95"]
        assert len(mc) == alphas and (mc.samples == 40).all()
        assert sweep_table.message.isna().all()  # no failure to explain
        for frame in (sweep_table.drop(columns="message"), samples, mc):
            numbers = frame.select_dtypes("number").to_numpy()
            assert np.isfinite(numbers).all()
        for png in ["summary.png", "trajectories.png", "mu2.png", "controls.png",
                    "montecarlo.png", "cost.png", "tradeoff.png", "montecarlo_trajectories.png"]:
            with Image.open(folder / png) as image:
                image.verify()
                assert image.size[0] > 300 and image.size[1] > 200
        assert (folder / "run.yaml").exists()


def test_any_integer_seed_is_a_seed(cli, tmp_path):
    # montecarlo.seed is "int" in the format: a negative one must load and be reproducible.
    text = (PROBLEMS / "zermelo.yaml").read_text().replace("  seed: 0", "  seed: -5")
    path = tmp_path / "negative-seed.yaml"
    path.write_text(text)
    for out in ("a", "b"):
        code, _, err = cli("montecarlo", path, "--alpha", "0", "--samples", "20", "--out",
                           tmp_path / out, "--no-plots")
        assert code == 0, err
    assert (tmp_path / "a" / "montecarlo.csv").read_bytes() == \
        (tmp_path / "b" / "montecarlo.csv").read_bytes()


def test_the_cost_figure_takes_a_mean_that_rounds_past_every_draw(tmp_path):
    # When J does not depend on p (the moon lander's fuel at a fixed tf), every draw gives
    # the same J, and their mean can come out 1e-17 beyond them: a min-max bar below zero,
    # which matplotlib refused, losing the figures of a finished run.
    from cdoc_cli._outputs.plots import _plot_cost

    J = -0.0561261761870834
    summary = pd.DataFrame({"alpha": [0.0, 1.0], "J_nominal": [J, J],
                            "J_mean": [J + 7e-18, J - 7e-18], "J_std": [7e-18, 7e-18],
                            "J_min": [J, J], "J_max": [J, J]})
    written = _plot_cost(lambda name: tmp_path / name, "moon lander", summary, {})
    assert [path.name for path in written] == ["cost.png", "tradeoff.png"]
    for path in written:
        with Image.open(path) as image:
            image.verify()

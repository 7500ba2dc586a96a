"""Control laws a file names (issue 34, item 5): `montecarlo.law: hold` replays each
solved control sampled at `hold_samples` equal steps and held, through every replay's own
breakpoints; checked per draw against a replay written here with scipy, not with cdoc."""

import numpy as np
import pytest
import yaml
from conftest import ROOT
from scipy.integrate import solve_ivp

import cdoc_cli as cdoc

ZERMELO = ROOT / "problems" / "zermelo.yaml"


def held(samples: int = 8, draws: int = 12):
    data = yaml.safe_load(ZERMELO.read_text())
    data["desensitize"]["alpha"] = [0.0, 100.0]
    data["montecarlo"].update(samples=draws, law="hold", hold_samples=samples)
    return cdoc.load(data)


@pytest.fixture(scope="module")
def replayed():
    problem = held()
    return problem, problem.montecarlo()


def test_a_held_control_replays_as_a_hand_written_zero_order_hold(replayed):
    _, result = replayed
    table = result.table
    for alpha in (0.0, 100.0):
        solved = result.sweep[alpha]
        steps = np.linspace(0.0, 1.0, 9)
        u = [float(np.ravel(solved.control(t))[0]) for t in steps[:-1]]  # u(t_k), held
        rows = table[table["alpha"] == alpha]
        for p, J in zip(rows["p"], rows["J"]):
            y = np.zeros(2)
            for k in range(8):
                y = solve_ivp(lambda t, z, c=u[k], p=p: [np.cos(c) + p * z[1], np.sin(c)],
                              (steps[k], steps[k + 1]), y, rtol=1e-12, atol=1e-13).y[:, -1]
            assert J == pytest.approx(-y[0], abs=1e-8)


def test_the_summary_names_the_law_and_leaves_the_open_loops_first_order(replayed):
    problem, result = replayed
    summary = result.summary
    assert list(summary["law"]) == ["hold 8", "hold 8"]
    assert summary["J_std_linear"].isna().all()  # mu(t0) is the solved control's, not this
    assert summary["J_std"].notna().all()
    open_loop = problem.montecarlo(control_law=cdoc.OpenLoop).summary
    assert list(open_loop["law"]) == ["open", "open"]
    assert open_loop["J_std_linear"].notna().all()


def test_an_unknown_law_is_refused_in_one_line(cli, tmp_path):
    text = ZERMELO.read_text().replace("  samples: 100\n", "  samples: 100\n  law: pid\n")
    assert "law: pid" in text
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    code, _, err = cli("show", path)
    assert code == 2 and "montecarlo.law" in err and "'hold'" in err
    assert len(err.strip().splitlines()) == 1

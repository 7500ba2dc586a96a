"""The public Python API (issue 14): the README's example runs as written, and its
numbers are the command line's."""

import re

import pandas as pd
import pytest
from conftest import ROOT


def readme_example() -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split("### Python API", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_readme_example_runs_as_written(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    example = readme_example().replace('"zermelo-figures"', repr(str(tmp_path / "figs")))
    namespace = {}
    exec(compile(example, "README.md", "exec"), namespace)  # noqa: S102 - our own README
    sweep, spread = namespace["sweep"], namespace["spread"]
    assert list(sweep.table["status"]) == ["solved"] * 3
    assert sweep.table["J"].iloc[0] == pytest.approx(-2.7807536, abs=1e-6)
    summary = spread.summary
    assert (summary["J_std"] - summary["J_std_linear"]).abs().max() < 1e-6
    assert {p.name for p in (tmp_path / "figs").glob("*.png")} >= {"summary.png",
                                                                 "montecarlo.png"}
    assert "lambda_x2' = -p*lambda_x1" in capsys.readouterr().out


def test_the_api_gives_the_command_lines_numbers(cli, tmp_path):
    import cdoc_cli as cdoc

    problem = cdoc.load(ROOT / "problems" / "lqr_b.yaml", segments=10, alpha=[0, 1000])
    ours = problem.montecarlo(samples=30, seed=2)
    code, _, err = cli("montecarlo", ROOT / "problems" / "lqr_b.yaml", "--segments", "10",
                       "--alpha", "0,1000", "--samples", "30", "--seed", "2", "--out",
                       tmp_path / "o", "--no-plots")
    assert code == 0, err
    theirs = pd.read_csv(tmp_path / "o" / "montecarlo_summary.csv")
    assert ours.summary["J_std"].to_numpy() == pytest.approx(theirs["J_std"].to_numpy(),
                                                              rel=1e-12)
    sweep = pd.read_csv(tmp_path / "o" / "sweep.csv")
    assert ours.sweep.table["mu0_b"].to_numpy() == pytest.approx(sweep["mu0_b"].to_numpy(),
                                                                 rel=1e-12)


def test_a_dict_problem_and_bad_input():
    import yaml

    import cdoc_cli as cdoc
    from cdoc_cli.yamlfile import read_yaml

    data = read_yaml(ROOT / "problems" / "zermelo.yaml")
    problem = cdoc.load(data, segments=10, alpha=[0])
    assert problem.solve().solved
    data["states"]["x1"]["intial"] = 0.0
    with pytest.raises(cdoc.InputError, match=r"states\.x1\.intial: unknown key"):
        cdoc.load(data)
    assert yaml  # the dict is what a YAML file gives


def test_only_the_api_is_public():
    import cdoc_cli

    assert set(cdoc_cli.__all__) == {"load", "Problem", "SweepResult", "MonteCarloResult",
                                     "CheckResult", "InputError"}
    with pytest.raises(AttributeError):
        cdoc_cli.Study  # noqa: B018 - internal

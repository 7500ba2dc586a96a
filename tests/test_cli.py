"""The command line as a user meets it: outputs, columns and numbers."""

import subprocess
import sys

import pandas as pd
import pytest
from conftest import PROBLEMS

ZERMELO = PROBLEMS / "zermelo.yaml"


def test_version(cli):
    from cdoc_cli import __version__

    code, out, _ = cli("--version")
    assert code == 0 and out.strip() == f"cdoc {__version__}"


def test_python_dash_m(tmp_path):
    result = subprocess.run([sys.executable, "-m", "cdoc_cli", "--help"], capture_output=True,
                            text=True, cwd=tmp_path)
    assert result.returncode == 0
    for command in ("solve", "sweep", "montecarlo", "show"):
        assert command in result.stdout


def test_show_prints_the_paper_equations(cli):
    code, out, _ = cli("show", ZERMELO)
    assert code == 0
    assert "lambda_x1' = 0" in out
    assert "lambda_x2' = -p*lambda_x1" in out
    assert "mu_p' = -x2*lambda_x1" in out
    assert "mu_p(tf) = 0" in out and "lambda_x1(tf) = -1" in out
    assert "2(n + l) = 2(2 + 1) = 6" in out


def test_solve_writes_the_contract_tables(cli, tmp_path):
    code, out, err = cli("solve", ZERMELO)
    assert code == 0, err
    assert "status: solved" in out and "J = -2.78075359" in out and "mu_p(t0)" in out
    folder = tmp_path / "results" / "zermelo"
    sweep = pd.read_csv(folder / "sweep.csv")
    assert list(sweep.columns[:8]) == ["alpha", "status", "J", "J_s", "sensitivity", "mu0_p",
                                       "solve_s", "iterations"]
    assert len(sweep) == 1 and sweep.alpha[0] == 0 and sweep.status[0] == "solved"
    assert sweep.J[0] == pytest.approx(-2.7807536, abs=1e-6)
    trajectory = pd.read_csv(folder / "trajectory.csv")
    assert list(trajectory.columns[:8]) == ["alpha", "t", "x1", "x2", "u", "lambda_x1",
                                            "lambda_x2", "mu_p"]
    # penalty (after the contract's columns) is w mu^2 before alpha
    assert trajectory.penalty.to_numpy() == pytest.approx(trajectory.mu_p.to_numpy() ** 2,
                                                          rel=1e-12, abs=1e-300)
    assert trajectory.t.iloc[0] == 0 and trajectory.t.iloc[-1] == 1
    assert trajectory.mu_p.iloc[0] == pytest.approx(sweep.mu0_p[0], rel=1e-12)
    assert (folder / "run.yaml").exists()


def test_solve_options_override_the_file(cli, tmp_path):
    code, out, err = cli("solve", ZERMELO, "--alpha", "100", "--segments", "10", "--degree",
                         "6", "--out", tmp_path / "o")
    assert code == 0, err
    sweep = pd.read_csv(tmp_path / "o" / "sweep.csv")
    assert sweep.alpha.tolist() == [100]
    trajectory = pd.read_csv(tmp_path / "o" / "trajectory.csv")
    assert len(trajectory) == 10 * 10 + 1  # ten fine points per segment and tf


def test_run_yaml_reproduces_the_run(cli, tmp_path):
    import yaml

    from cdoc_cli._model.spec import ProblemSpec

    code, _, err = cli("sweep", ZERMELO, "--alpha", "0,10", "--segments", "10", "--out",
                       tmp_path / "o", "--no-plots")
    assert code == 0, err
    record = yaml.safe_load((tmp_path / "o" / "run.yaml").read_text())
    assert record["complete"] and record["command"] == "sweep"
    assert set(record["versions"]) >= {"cdoc", "python", "casadi", "numpy", "pandas"}
    problem = ProblemSpec.model_validate(record["problem"])  # the resolved problem
    assert problem.alphas == [0.0, 10.0] and problem.transcription.segments == 10
    assert record["alphas_solved"] == [0.0, 10.0] and record["alphas_reused"] == []
    # Solving the recorded problem file gives the same table.
    again = tmp_path / "again.yaml"
    again.write_text(yaml.safe_dump(record["problem"]))
    code, _, err = cli("sweep", again, "--out", tmp_path / "again", "--no-plots")
    assert code == 0, err
    first = pd.read_csv(tmp_path / "o" / "sweep.csv").drop(columns="solve_s")
    second = pd.read_csv(tmp_path / "again" / "sweep.csv").drop(columns="solve_s")
    pd.testing.assert_frame_equal(first, second)


@pytest.mark.parametrize("method, count", [("sensitivity-matrix", "(n + l)^2 + n + l = 12"),
                                           ("sensitivity-function", "n + n l = 4")])
def test_show_prints_other_methods(cli, tmp_path, method, count):
    text = ZERMELO.read_text().replace("  weights: {p: 1.0}",
                                       f"  method: {method}\n  weights: {{p: 1.0}}")
    path = tmp_path / "variant.yaml"
    path.write_text(text)
    code, out, err = cli("show", path)
    assert code == 0, err
    assert f"method: {method}" in out and count in out


def test_shell_completion_is_on():
    import os
    import subprocess
    import sys

    env = {**os.environ, "_CDOC_COMPLETE": "complete_bash", "COMP_WORDS": "cdoc sw",
           "COMP_CWORD": "1"}
    result = subprocess.run([sys.executable, "-c", "from cdoc_cli.cli import main; main()"],
                            env=env, capture_output=True, text=True)
    assert result.returncode == 0 and result.stdout.split() == ["sweep"], result


def test_progress_in_a_log_is_lines(capsys, monkeypatch):
    """Off a terminal (here: pytest's captured stderr) progress is plain lines: one when
    the step ends, and one every LOG_EVERY seconds while it runs, even while one long
    solve advances nothing."""
    import time

    from cdoc_cli.cli import _RichReporter

    reporter = _RichReporter()
    with reporter.progress("zermelo: solving 3 alpha", 3) as advance:
        advance(1)
        advance(2)
    assert capsys.readouterr().err.splitlines() == ["zermelo: solving 3 alpha: 3/3 in 0.0 s"]
    monkeypatch.setattr(_RichReporter, "LOG_EVERY", 0.05)
    with reporter.progress("step", 2) as advance:
        time.sleep(0.3)  # one long solve: about six lines while it runs
        advance(2)
    lines = [line.split(" in ")[0] for line in capsys.readouterr().err.splitlines()]
    assert lines[-1] == "step: 2/2" and lines.count("step: 2/2") <= 2
    assert 2 <= lines.count("step: 0/2") <= 7, lines


SOLVE_IMPORTS = """
import sys
from cdoc_cli.cli import main
sys.argv = ["cdoc", "solve", {problem!r}, "--out", {out!r}]
try:
    main()
except SystemExit as done:
    assert done.code == 0, done.code
print(sorted({{name.split(".")[0] for name in sys.modules}} & {{"rich", "pandas", "scipy",
       "matplotlib", "joblib"}}))
"""


def test_a_solve_in_a_log_imports_none_of_the_heavy_modules(tmp_path):
    """`cdoc solve` off a terminal needs neither the tables' pandas, the replays' scipy,
    the figures' matplotlib, the workers' joblib nor rich's bars (start-up, issue 13)."""
    script = SOLVE_IMPORTS.format(problem=str(ZERMELO), out=str(tmp_path / "o"))
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().splitlines()[-1] == "[]"


def test_bare_cdoc_prints_the_help(cli):
    code, out, err = cli()
    assert code == 0 and err == ""
    assert out.startswith("Usage: cdoc") and len(out.splitlines()) > 10
    assert "montecarlo" in out


def test_the_terminal_sweep_table_uses_the_csv_names(cli, tmp_path):
    code, out, err = cli("sweep", ZERMELO, "--alpha", "0", "--out", tmp_path / "o",
                         "--no-plots")
    assert code == 0, err
    header = (tmp_path / "o" / "sweep.csv").read_text().splitlines()[0].split(",")
    for name in ("error_estimate", "iterations", "mu0_p"):
        assert name in header and name in out

"""`cdoc diff`, `cdoc batch --baseline` and the batch's report.md (issue 14)."""

from pathlib import Path

import pytest
from conftest import ROOT

ZERMELO = ROOT / "problems" / "zermelo.yaml"


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    """The same small sweep and Monte-Carlo run twice into two folders."""
    from typer.testing import CliRunner

    from cdoc_cli.cli import app

    root = tmp_path_factory.mktemp("runs")
    for name in ("a", "b"):
        result = CliRunner().invoke(app, ["montecarlo", str(ZERMELO), "--alpha", "0,100",
                                          "--segments", "10", "--samples", "20", "--out",
                                          str(root / name), "--no-plots"])
        assert result.exit_code == 0, result.output
    return root / "a", root / "b"


def change_cell(path: Path, row: int, column: str, factor: float) -> str:
    """Multiply one number of a CSV by `factor`, leaving every other byte alone."""
    lines = path.read_text().splitlines(keepends=True)
    header = lines[0].rstrip("\n").split(",")
    cells = lines[row + 1].rstrip("\n").split(",")
    index = header.index(column)
    old = cells[index]
    cells[index] = repr(float(old) * factor)
    lines[row + 1] = ",".join(cells) + "\n"
    path.write_text("".join(lines))
    return old


def test_a_rerun_does_not_move(cli, two_runs):
    a, b = two_runs
    code, out, err = cli("diff", b, a)
    assert code == 0, out + err
    assert "nothing moved" in out
    assert "4 tables compared" in out


def test_one_number_moved_by_1e_3_is_named(cli, two_runs, tmp_path):
    import shutil

    a, b = two_runs
    moved = tmp_path / "moved"
    shutil.copytree(a, moved)
    old = change_cell(moved / "sweep.csv", 1, "J", 1 + 1e-3)
    code, out, err = cli("diff", b, moved)
    assert code == 1
    lines = [line for line in out.splitlines() if line.startswith("sweep.csv")]
    assert len(lines) == 1, out
    assert lines[0].startswith("sweep.csv row 1 (alpha=100) J: ")
    assert float(lines[0].split(": ")[1].split(" -> ")[0]) == float(old)
    assert "1 moved" in err
    # within a looser tolerance it is not a move; timing columns never are
    assert cli("diff", b, moved, "--rtol", "2e-3")[0] == 0
    change_cell(moved / "sweep.csv", 0, "solve_s", 7.0)
    assert cli("diff", b, moved, "--rtol", "2e-3")[0] == 0


def test_a_missing_table_or_folder(cli, two_runs, tmp_path):
    import shutil

    a, b = two_runs
    fewer = tmp_path / "fewer"
    shutil.copytree(a, fewer)
    (fewer / "montecarlo.csv").unlink()
    code, out, _ = cli("diff", b, fewer)
    assert code == 1 and "montecarlo.csv: in " in out and "-> missing" in out
    code, _, err = cli("diff", b, tmp_path / "nowhere")
    assert code == 2 and "RESULTS" in err and len(err.strip().splitlines()) == 1


def test_batch_report_and_baseline(cli, tmp_path):
    failing = tmp_path / "stuck.yaml"
    failing.write_text(ZERMELO.read_text().replace("name: zermelo", "name: stuck")
                       + "\nsolver: {max_iter: 2}\n")
    config = tmp_path / "batch.yaml"
    config.write_text("jobs: 1\nplots: true\noverrides: {samples: 10, seed: 1, "
                      "segments: 10}\nproblems:\n"
                      f"  - {{file: {ZERMELO}, alpha: [0, 100]}}\n"
                      f"  - {{file: {failing}, alpha: [0], refine: false}}\n")
    code, _, err = cli("batch", config, "--out", tmp_path / "one")
    assert code == 1, err  # the stuck problem does not solve
    report = (tmp_path / "one" / "report.md").read_text()
    assert "## zermelo:" in report and "## stuck:" in report
    zermelo = report.split("## zermelo:")[1].split("## stuck:")[0]
    assert "Sweep:" in zermelo and "Monte-Carlo:" in zermelo
    assert zermelo.count("| solved |") == 2
    # the sweep's table says dJ/dp (mu0, what C-DOC is about) under the CSV's own names
    assert "| alpha | status | J | J_s | sensitivity | mu0_p | error_estimate | nodes |" \
        in zermelo
    assert "(zermelo/summary.png)" in zermelo  # figures linked relative to the report
    stuck = report.split("## stuck:")[1]
    assert "Not solved:" in stuck and "- alpha = 0: max\\_iter" in stuck
    # a re-run against the first as baseline: nothing moved, so only the failure counts
    code, out, err = cli("batch", config, "--out", tmp_path / "two", "--no-plots",
                         "--baseline", tmp_path / "one")
    assert code == 1 and "nothing moved" in out + err
    assert not list((tmp_path / "two" / "zermelo").glob("*.png"))
    change_cell(tmp_path / "one" / "zermelo" / "montecarlo_summary.csv", 0, "J_std", 1.01)
    code, out, err = cli("batch", config, "--out", tmp_path / "three", "--no-plots",
                         "--baseline", tmp_path / "one")
    assert code == 1 and "zermelo/montecarlo_summary.csv row 0 (alpha=0) J_std" in out
    assert "moved from the baseline" in err


def test_rows_pair_by_their_keys_not_their_position(cli, tmp_path):
    # another --samples: the baseline has draws 0-4 of two alphas, the results 0-6; the
    # common draws agree, so only the added rows are reported, never one draw's J
    # against another's
    import pandas as pd

    def table(samples):
        rows = [{"alpha": alpha, "sample": j, "p": 10 + j / 10, "J": alpha + j, "status": "ok"}
                for alpha in (0, 100) for j in range(samples)]
        return pd.DataFrame(rows)

    for name, samples in (("old", 5), ("new", 7)):
        (tmp_path / name).mkdir()
        table(samples).to_csv(tmp_path / name / "montecarlo.csv", index=False)
    code, out, err = cli("diff", tmp_path / "old", tmp_path / "new")
    assert code == 1
    lines = [line for line in out.splitlines() if line.startswith("montecarlo.csv")]
    assert len(lines) == 4 and all(line.endswith(": missing -> a row") for line in lines)
    assert "(alpha=100, sample=6)" in out and "J:" not in out
    assert "4 moved" in err


def test_diff_says_so_when_the_baseline_looks_newer(cli, two_runs):
    import os

    a, b = two_runs  # b written after a
    os.utime(a / "run.yaml", (1e9, 1e9))
    code, _, err = cli("diff", b, a)
    assert code == 0 and "takes the baseline (old) first" in err
    code, _, err = cli("diff", a, b)
    assert code == 0 and "note" not in err

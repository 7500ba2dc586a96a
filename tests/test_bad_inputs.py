"""Every file of the bad-input corpus: exit code 2, one line naming the file and the YAML
path, no traceback, nothing created under the output folder."""

from pathlib import Path

import pytest

CORPUS = sorted((Path(__file__).parent / "bad_inputs").glob("*.yaml"))
SPECIAL = {"empty.yaml": "is empty"}


def expectation(path: Path) -> str:
    if path.name in SPECIAL:
        return SPECIAL[path.name]
    first = path.read_bytes().split(b"\n", 1)[0].decode("ascii")
    assert first.startswith("# expect: "), path
    return first[len("# expect: "):]


def test_corpus_is_large():
    assert len(CORPUS) >= 40


@pytest.mark.parametrize("path", CORPUS, ids=lambda p: p.stem)
@pytest.mark.parametrize("command", ["solve", "sweep", "montecarlo", "show"])
def test_bad_file_is_refused(cli, tmp_path, path, command):
    out = tmp_path / "out"
    args = [command, path] + ([] if command == "show" else ["--out", out])
    code, stdout, stderr = cli(*args)
    assert code == 2
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert str(path) in lines[0]
    assert expectation(path) in lines[0]
    assert "Traceback" not in stderr + stdout
    assert "\x1b" not in stderr  # a crafted key never reaches the terminal raw
    assert not out.exists()
    assert not (tmp_path / "results").exists()


def test_missing_file_and_folder(cli, tmp_path):
    code, _, err = cli("solve", tmp_path / "nope.yaml")
    assert code == 2 and "no such problem file" in err and len(err.strip().splitlines()) == 1
    code, _, err = cli("solve", tmp_path)
    assert code == 2 and "is a folder" in err


@pytest.mark.parametrize("options, option", [
    (["--segments", "0"], "--segments"),
    (["--degree", "99"], "--degree"),
    (["--alpha", "-1"], "--alpha"),
    (["--alpha", "1,x"], "--alpha"),
    (["--alpha", "inf"], "--alpha"),
    (["--jobs", "0"], "--jobs"),
    (["--samples", "0"], "--samples"),
    (["--segments", "many"], "--segments"),
    (["--no-such-option"], "--no-such-option"),
])
def test_bad_options_are_refused(cli, tmp_path, options, option):
    problem = Path(__file__).parent.parent / "problems" / "zermelo.yaml"
    code, _, err = cli("montecarlo", problem, "--out", tmp_path / "out", *options)
    assert code == 2
    assert len(err.strip().splitlines()) == 1, err
    assert option in err
    assert not (tmp_path / "out").exists()


def test_subprocess_shows_no_traceback(tmp_path):
    import subprocess
    import sys

    bad = Path(__file__).parent / "bad_inputs" / "expr_attribute.yaml"
    result = subprocess.run([sys.executable, "-m", "cdoc_cli", "solve", str(bad), "--out",
                             str(tmp_path / "o")], capture_output=True, text=True,
                            cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "dynamics.x1" in result.stderr
    assert "Traceback" not in result.stderr


def test_out_that_is_a_file_is_refused(cli, tmp_path):
    problem = Path(__file__).parent.parent / "problems" / "zermelo.yaml"
    target = tmp_path / "a-file"
    target.write_text("keep me")
    code, _, err = cli("solve", problem, "--out", target)
    assert code == 2 and "--out" in err and len(err.strip().splitlines()) == 1
    assert target.read_text() == "keep me"


@pytest.mark.parametrize("text, line", [
    ("dynamcs: {}", "dynamcs: unknown key; did you mean 'dynamics'?"),
    ("time: {final: 1, strt: 0}", "time.strt: unknown key (allowed here: initial, final, stop)"),
    ("solver: {maxiter: 3}", "solver.maxiter: unknown key; did you mean 'max_iter'?"),
])
def test_misspelt_keys_get_a_suggestion(cli, tmp_path, text, line):
    base = (Path(__file__).parent.parent / "problems" / "zermelo.yaml").read_text()
    base = base.replace("time:\n  initial: 0.0\n  final: 1.0\n", "") if "time" in text else base
    path = tmp_path / "misspelt.yaml"
    path.write_text(base + "\n" + text + "\n")
    code, _, err = cli("solve", path, "--out", tmp_path / "o")
    assert code == 2 and err.strip().endswith(line), err


def test_batch_config_errors_name_the_config_path(cli, tmp_path):
    path = tmp_path / "run.yaml"
    path.write_text("problems:\n  - {fil: x.yaml}\n")
    code, _, err = cli("batch", path)
    assert code == 2
    assert err.strip().endswith("problems[0].fil: unknown key; did you mean 'file'?")

"""Refusals in the file's words, no traceback from a number the schema accepts, and a
`diff` that compares keys by value within bounded time and memory (issue 32)."""

import hashlib
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import PROBLEMS

from cdoc_cli._model.spec import parse_spec
from cdoc_cli._outputs import regression
from cdoc_cli.errors import InputError

ZERMELO = PROBLEMS / "zermelo.yaml"
# what pydantic names a union's members and validators: never part of a YAML path
JARGON = ("function-", "dict[", "list[", "[str", "union", "pydantic", "validation error",
          "_number", "literal[")


def cdoc(*args, timeout=180, env=None):
    result = subprocess.run([sys.executable, "-m", "cdoc_cli", *map(str, args)],
                            capture_output=True, text=True, timeout=timeout, env=env)
    return result.returncode, result.stdout, result.stderr


def zermelo_data():
    return yaml.safe_load(ZERMELO.read_text())


def _leaves(data, path=()):
    """(path, value) of every scalar and weights block of a problem's data."""
    if isinstance(data, dict):
        for key, value in data.items():
            yield from _leaves(value, (*path, key))
    elif isinstance(data, list) and data and not isinstance(data[0], (dict, list)):
        yield path, data
    elif isinstance(data, list):
        for i, value in enumerate(data):
            yield from _leaves(value, (*path, i))
    else:
        yield path, data


def _set(data, path, value):
    for part in path[:-1]:
        data = data[part]
    data[path[-1]] = value


BAD_VALUES = ["text", float("nan"), float("inf"), -1.0, 1e308, True, None, [1, 2],
              {"a": 1}, [[1.0, float("nan")], [0.0, 1.0]]]


def test_every_refusal_names_the_files_path_and_no_validator():
    base = zermelo_data()
    paths = [path for path, _ in _leaves(base)] + [("feedback", "Q"), ("feedback", "R"),
                                                   ("feedback", "Qf")]
    refused = 0
    for path in paths:
        for bad in BAD_VALUES:
            data = zermelo_data()
            _set(data, path, bad)
            try:
                parse_spec(data, "p.yaml")
            except InputError as error:
                refused += 1
                text = str(error)
                assert "\n" not in text and not any(word in text.lower() for word in JARGON), \
                    (path, bad, text)
                where = text.split(": ")[1]
                assert where.split(".")[0].split("[")[0] in data, (path, bad, text)
            except Exception as error:  # anything else is a crash, not a refusal
                raise AssertionError(f"{path} = {bad!r}: {type(error).__name__}: "
                                     f"{error}") from error
    assert refused > 200


@pytest.mark.parametrize("value, words", [
    ("x", "expected a mapping or a list, got a string"),
    (float("nan"), "expected a mapping or a list, got a number"),
    ({"x1": float("nan")}, "feedback.Q.x1: expected a finite number"),
    ([[1.0, float("nan")], [0.0, 1.0]], "feedback.Q[0][1]: expected a finite number"),
])
def test_feedback_weights_are_refused_in_the_files_words(value, words):
    data = zermelo_data()
    data["feedback"]["Q"] = value
    with pytest.raises(InputError, match=words.replace("[", r"\[").replace("]", r"\]")):
        parse_spec(data, "p.yaml")


@pytest.mark.parametrize("option, value", [("--max-seconds", "-1"),
                                           ("--max-seconds", "nan"),
                                           ("--max-nodes", "0")])
def test_options_are_named_as_they_are_spelt(cli, tmp_path, option, value):
    code, _, err = cli("sweep", ZERMELO, option, value, "--out", tmp_path / "o")
    assert code == 2 and f"{option}:" in err and "_" not in err.split(":")[2], err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("alpha", [1e13, b"10", "10", True, float("nan"), -1.0, [0, "x"]])
def test_api_alphas_are_checked_as_the_files_are(alpha):
    from cdoc_cli import load

    problem = load(ZERMELO)
    with pytest.raises(InputError, match="solve: alpha|sweep: alphas"):
        problem.sweep(alpha) if isinstance(alpha, list) else problem.solve(alpha)


@pytest.mark.parametrize("key, value", [("std", 1e160), ("std", 1e308)])
def test_a_variance_that_overflows_is_refused(cli, tmp_path, key, value):
    data = zermelo_data()
    data["parameters"]["p"] = {"nominal": 10.0, key: value}
    data["montecarlo"]["distribution"] = "normal"
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(data))
    for command in (("solve", "--out", tmp_path / "o"), ("show",)):
        code, _, err = cli(command[0], path, *command[1:])
        assert code == 2 and "parameters.p.std" in err and "Traceback" not in err, err


def test_a_range_whose_variance_overflows_is_refused():
    data = zermelo_data()
    data["parameters"]["p"] = {"nominal": 0.0, "range": [-1e160, 1e160]}
    with pytest.raises(InputError, match="parameters.p.range"):
        parse_spec(data, "p.yaml")


def test_a_matplotlib_backend_the_environment_names_does_not_matter(tmp_path):
    import os

    env = {**os.environ, "MPLBACKEND": "nonsense"}
    code, _, err = cdoc("montecarlo", ZERMELO, "--alpha", "0", "--samples", "10",
                        "--segments", "10", "--out", tmp_path / "o", env=env)
    assert code == 0 and "Traceback" not in err, err
    assert list((tmp_path / "o").glob("*.png"))


def test_a_closed_loop_only_batch_entry_writes_its_report(cli, tmp_path):
    config = tmp_path / "batch.yaml"
    config.write_text(yaml.safe_dump({"problems": [
        {"file": str(ZERMELO), "loop": "closed", "alpha": [0], "samples": 10,
         "segments": 10}]}))
    code, _, err = cli("batch", config, "--no-plots", "--out", tmp_path / "o")
    assert code == 0 and "Traceback" not in err, err
    summary = pd.read_csv(tmp_path / "o" / "batch_summary.csv")
    assert summary.problem.tolist() == ["zermelo"] and "effort_mean" in summary
    assert (tmp_path / "o" / "report.md").is_file()


# -- diff -------------------------------------------------------------------------------

def _folders(tmp_path, old: str, new: str):
    a, b = tmp_path / "a", tmp_path / "b"
    for folder, text in ((a, old), (b, new)):
        folder.mkdir()
        (folder / "sweep.csv").write_text(text)
    return a, b


@pytest.mark.parametrize("new_alphas", ["0.0,10.0,100.0", "-0.0,1e1,1.0e2", "0,10,100"])
def test_diff_pairs_numeric_keys_by_value(tmp_path, new_alphas):
    old = "alpha,J\n0,1.5\n10,2.5\n100,3.5\n"
    new = "alpha,J\n" + "".join(f"{a},{j}\n" for a, j in zip(new_alphas.split(","),
                                                              (1.5, 2.5, 3.5)))
    a, b = _folders(tmp_path, old, new)
    found = regression.compare_folders(b, a)
    assert found.total == 0, [str(m) for m in found.moved]
    code, _, _ = cdoc("diff", a, b)
    assert code == 0


def test_diff_still_tells_keys_apart(tmp_path):
    a, b = _folders(tmp_path, "alpha,J\n0,1\n10,2\n", "alpha,J\n0,1\n11,2\n")
    found = regression.compare_folders(b, a)
    assert [(m.old, m.new) for m in found.moved] == [("a row", "missing"),
                                                     ("missing", "a row")]


def test_diff_does_not_read_a_line_past_its_bound(tmp_path, monkeypatch):
    monkeypatch.setattr(regression, "MAX_LINE_BYTES", 10_000)
    a, b = _folders(tmp_path, "alpha,J\n0,1\n", ",".join(["c"] * 20_000) + "\n1\n")
    found = regression.compare_folders(b, a)
    assert found.total == 1 and "a line of 39," in found.moved[0].new


def test_diff_of_many_unmatched_rows_is_quick(tmp_path):
    rows = 200_000
    old = pd.DataFrame({"alpha": 0.0, "sample": np.arange(rows), "J": 1.0})
    new = pd.DataFrame({"alpha": 1.0, "sample": np.arange(rows), "J": 1.0})
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir(), b.mkdir()
    old.to_csv(a / "montecarlo.csv", index=False)
    new.to_csv(b / "montecarlo.csv", index=False)
    started = time.monotonic()
    found = regression.compare_folders(b, a)
    assert found.total == 2 * rows and len(found.moved) == 1000
    assert time.monotonic() - started < 60  # a deadline: it was minutes for 2e6 rows


# -- a refusal writes nothing ---------------------------------------------------------------

def _checksums(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            if p.is_file() and not p.is_symlink() else "link" if p.is_symlink() else "dir"
            for p in sorted(folder.rglob("*"))}


def _bad_file(tmp_path, out):
    path = tmp_path / "bad.yaml"
    path.write_text("name: bad\ntime: {final: -1}\n")
    return ("solve", path, "--out", out)


def _archive_link(tmp_path, out):
    (tmp_path / "elsewhere").mkdir()
    (out / "archive").symlink_to(tmp_path / "elsewhere")
    return ("solve", ZERMELO, "--alpha", "10", "--segments", "10", "--out", out)


def _cache_link(tmp_path, out):
    (tmp_path / "elsewhere").mkdir()
    (out / ".cache").rename(tmp_path / "moved-cache")
    (out / ".cache").symlink_to(tmp_path / "elsewhere")
    return ("sweep", ZERMELO, "--alpha", "0,10", "--segments", "10", "--out", out)


def _foreign_manifest(tmp_path, out):
    (out / ".cdoc-manifest.json").write_text('{"files": {"sweep.csv": "0"}}')
    return ("solve", ZERMELO, "--alpha", "10", "--segments", "10", "--out", out)


def _users_file(tmp_path, out):
    (out / "notes.txt").write_text("mine")
    return ("solve", ZERMELO, "--alpha", "10", "--segments", "10", "--out", out)


def _bad_option(tmp_path, out):
    return ("montecarlo", ZERMELO, "--samples", "0", "--out", out)


@pytest.mark.parametrize("refusal", [_bad_file, _archive_link, _cache_link,
                                     _foreign_manifest, _users_file, _bad_option])
def test_a_refusal_leaves_out_as_it_was(cli, tmp_path, refusal):
    out = tmp_path / "o"
    code, _, err = cli("solve", ZERMELO, "--alpha", "0", "--segments", "10", "--out", out)
    assert code == 0, err
    args = refusal(tmp_path, out)
    before = _checksums(out)
    code, _, err = cli(*args)
    assert code == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert _checksums(out) == before
    assert not list((tmp_path / "elsewhere").glob("*")) if (tmp_path / "elsewhere").exists() \
        else True


def test_a_symlink_loop_as_out_is_bad_input(tmp_path):
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    config = tmp_path / "batch.yaml"
    config.write_text(yaml.safe_dump({"problems": [{"file": str(ZERMELO), "alpha": [0],
                                                    "samples": 5, "segments": 10}]}))
    for args in (("batch", config, "--no-plots"), ("solve", ZERMELO, "--alpha", "0")):
        code, _, err = cdoc(*args, "--out", loop)
        assert code == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1, err


# -- the extremes of what is accepted: a status or a one-line refusal, never a traceback --

EXTREMES = (1e300, -1e300, 1e-300, -1e-300, 0, 1e12, 2**63, -(2**63))


def _numeric_leaves(data, path=()):
    if isinstance(data, dict):
        for key, value in data.items():
            yield from _numeric_leaves(value, (*path, key))
    elif isinstance(data, list):
        for i, value in enumerate(data):
            yield from _numeric_leaves(value, (*path, i))
    elif isinstance(data, (int, float)) and not isinstance(data, bool):
        yield path


def _zermelo_small():
    data = zermelo_data()
    data["desensitize"]["alpha"] = [0, 10]
    data["transcription"].update(segments=4, max_seconds=2)
    data["montecarlo"]["samples"] = 3
    return data


def test_every_accepted_extreme_builds_and_shows():
    import cdoc_cli as cdoc

    accepted = 0
    for path in _numeric_leaves(_zermelo_small()):
        for value in EXTREMES:
            data = _zermelo_small()
            _set(data, path, value)
            try:
                problem = cdoc.load(data)
                problem.describe()
            except InputError as error:
                assert "\n" not in str(error)
                continue
            accepted += 1
    assert accepted > 20


@pytest.mark.slow
def test_every_accepted_extreme_solves_replays_and_closes_the_loop_or_says_why():
    import cdoc_cli as cdoc

    for path in _numeric_leaves(_zermelo_small()):
        for value in EXTREMES[:3] + EXTREMES[4:7]:
            data = _zermelo_small()
            _set(data, path, value)
            try:
                problem = cdoc.load(data)
            except InputError:
                continue
            sweep = problem.sweep()
            problem.montecarlo(sweep)
            problem.closed_loop(sweep)  # about 6 minutes in all (137 accepted files)


@pytest.mark.parametrize("option, values", [
    ("--samples", ["0", "1", "-5", "99999999999", "1.5"]),
    ("--seed", ["-9223372036854775808", "18446744073709551615", "1e3"]),
    ("--jobs", ["0", "-1", "100000"]),
    ("--segments", ["0", "1", "10000000"]),
    ("--degree", ["0", "1", "1000"]),
    ("--tolerance", ["0", "1e-300", "1e300", "nan", "inf"]),
    ("--max-seconds", ["1e-300", "1e7", "1e300", "inf"]),
    ("--max-nodes", ["1", "10000000", "99999999999999999999"]),
    ("--alpha", ["1e12", "1e13", "-0", "nan", "0,,1", ""]),
])
def test_cli_options_at_their_extremes_give_a_status_or_one_line(cli, tmp_path, option,
                                                                  values):
    for i, value in enumerate(values):
        code, _, err = cli("montecarlo", ZERMELO, "--alpha", "0", "--samples", "3",
                           "--segments", "4", "--max-seconds", "5", "--no-plots",
                           option, value, "--out", tmp_path / f"o{i}")
        assert code in (0, 1, 2) and "Traceback" not in err, (option, value, err)
        if code == 2:
            assert len(err.strip().splitlines()) == 1, (option, value, err)
            assert not (tmp_path / f"o{i}").exists()

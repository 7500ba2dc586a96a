"""Hostile folders, caches and titles (issue 21): no planted code loaded, no link followed
out of a folder, no user file moved or deleted, nothing a title says rendered as markup,
no command that hangs, crashes or accepts a bad argument silently.

Each class of the issue has its cases here; those that could hang run cdoc in a child
process under a deadline, so a regression fails instead of stalling the suite."""

import hashlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import casadi as cs
import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import PROBLEMS

from cdoc_cli._replay.compiled import compiler

ZERMELO = PROBLEMS / "zermelo.yaml"
needs_compiler = pytest.mark.skipif(compiler() is None, reason="no C compiler on this machine")


def cdoc(*args, timeout=120, cwd=None):
    """`cdoc ARGS` in a child process under a deadline: (exit code, stdout, stderr)."""
    result = subprocess.run([sys.executable, "-m", "cdoc_cli", *map(str, args)],
                            capture_output=True, text=True, timeout=timeout, cwd=cwd)
    return result.returncode, result.stdout, result.stderr


def listing(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and not p.is_symlink()}


def zermelo_file(tmp_path: Path, name="zermelo", **changes) -> Path:
    problem = yaml.safe_load(ZERMELO.read_text())
    problem.update(changes)
    problem["name"] = name
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(problem, sort_keys=False))
    return path


def one_line_error(code, err):
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err


# -- 1. code from a planted file --------------------------------------------------------

def _square():
    x = cs.SX.sym("x")
    return cs.Function("square", [x], [x**2])


def _evil_library(tmp_path: Path, marker: Path) -> bytes:
    """A shared library whose loading writes `marker` (what a planted file would do)."""
    source = tmp_path / "evil.c"
    source.write_text('#include <stdio.h>\n__attribute__((constructor)) static void planted'
                      f'(void) {{ FILE *f = fopen("{marker}", "w"); if (f) fclose(f); }}\n'
                      "int square_n_in(void) { return 1; }\n")
    library = tmp_path / "evil.so"
    subprocess.run([compiler(), "-shared", "-fPIC", str(source), "-o", str(library)],
                   check=True, capture_output=True)
    return library.read_bytes()


@needs_compiler
@pytest.mark.parametrize("plant", ["no record", "old record", "link", "truncated"])
def test_a_planted_or_damaged_library_is_never_loaded(tmp_path, plant):
    from cdoc_cli._replay.compiled import compiled

    cache = tmp_path / "cache"
    function, why = compiled(_square(), cache)
    assert why == "" and float(function(3.0)) == 9.0
    library = next(cache.glob("*.so"))
    record = Path(f"{library}.sha256")
    marker = tmp_path / "planted-code-ran"
    evil = _evil_library(tmp_path, marker)
    if plant == "no record":
        library.write_bytes(evil)
        record.unlink()
    elif plant == "old record":
        library.write_bytes(evil)
    elif plant == "link":
        library.unlink()
        library.symlink_to(tmp_path / "evil.so")
    else:
        library.write_bytes(library.read_bytes()[:4096])  # would be SIGBUS once mapped
    again, why = compiled(_square(), cache)
    assert not marker.exists()
    assert why == "" and float(again(4.0)) == 16.0  # rebuilt, verified, loaded
    assert not library.is_symlink()
    assert record.read_text().strip() == hashlib.sha256(library.read_bytes()).hexdigest()


@needs_compiler
def test_a_cache_that_is_a_link_or_shared_is_not_used(tmp_path):
    from cdoc_cli._replay.compiled import compiled

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (tmp_path / "linked").symlink_to(elsewhere)
    function, why = compiled(_square(), tmp_path / "linked")
    assert function is None and "symbolic link" in why and not list(elsewhere.iterdir())
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    function, why = compiled(_square(), shared)
    assert function is None and "others may write" in why and not list(shared.iterdir())


def _power(n):
    x = cs.SX.sym("x")
    return cs.Function("square", [x], [x ** n])


@needs_compiler
def test_the_cache_keeps_its_most_recently_used_libraries_within_its_bound(tmp_path,
                                                                           monkeypatch):
    import cdoc_cli._replay.compiled as module

    cache = tmp_path / "cache"
    libraries = []
    for n in (2, 3):
        function, why = module.compiled(_power(n), cache)
        assert why == "" and float(function(2.0)) == 2.0 ** n
        libraries.append(next(p for p in cache.glob("*.so") if p not in libraries))
    squared, cubed = libraries
    os.utime(squared, (1e9, 1e9))  # squared was built first, cubed later...
    os.utime(cubed, (1.5e9, 1.5e9))
    assert module.compiled(_power(2), cache)[1] == ""  # ...and squared used since
    stale = cache / f".{'a' * 24}.so.123.0badf00d.part"
    fresh = cache / f".{'b' * 24}.so.{'c' * 16}.sha256.part"
    assert module._record(cache, stale.name, fresh.name)  # two builds cdoc began
    # a user's files named as cdoc names its own, never recorded: never removed
    users = [cache / "0123456789abcdef01234567.so", cache / "0123456789abcdef01234567.so.sha256",
             cache / f".{'e' * 24}.so.123.0badf00d.part"]
    for part, age in ((stale, 2 * module.STALE_PART_SECONDS), (fresh, 1.0),
                      *((path, 2 * module.STALE_PART_SECONDS) for path in users)):
        part.write_bytes(b"partial")
        os.utime(part, (time.time() - age,) * 2)
    other = cache / "notes.txt"
    other.write_text("not cdoc's")
    (cache / f"{'d' * 24}.so").symlink_to(other)
    monkeypatch.setattr(module, "MAX_CACHE_BYTES", int(2.5 * squared.stat().st_size))
    function, why = module.compiled(_power(4), cache)
    assert why == "" and float(function(2.0)) == 16.0
    assert not cubed.exists() and not Path(f"{cubed}.sha256").exists()
    assert squared.exists() and Path(f"{squared}.sha256").exists()
    assert len([path for path in cache.glob("*.so.sha256") if path not in users]) == 2
    assert not stale.exists() and fresh.exists() and other.exists()
    assert all(path.exists() for path in users)
    assert (cache / f"{'d' * 24}.so").is_symlink()  # not a library cdoc built: left alone
    again, why = module.compiled(_power(3), cache)  # what was pruned is built again
    assert why == "" and float(again(2.0)) == 8.0


@needs_compiler
def test_the_cache_loads_only_this_users_files_and_overwrites_none(tmp_path):
    import cdoc_cli._replay.compiled as module

    cache = tmp_path / "cache"
    function, why = module.compiled(_power(2), cache)
    assert why == ""
    library = next(cache.glob("*.so"))
    if os.getuid() == 0:  # root can hand the files to another user, as one could find them
        for path in (library, Path(f"{library}.sha256")):
            os.chown(path, 4321, 4321)
        assert module._verified(library) is None  # built again, not loaded
    blocked = tmp_path / "blocked"
    blocked.mkdir(mode=0o700)
    # a user's file with the very name the next build would write is left as it is
    function, why = module.compiled(_power(3), blocked)
    assert why == ""
    digest_of_cube = next(blocked.glob("*.so")).name
    other = tmp_path / "other"
    other.mkdir(mode=0o700)
    (other / digest_of_cube).write_bytes(b"the user's own")
    function, why = module.compiled(_power(3), other)
    assert function is None and "cdoc did not write it" in why
    assert (other / digest_of_cube).read_bytes() == b"the user's own"


@needs_compiler
def test_a_cache_that_cannot_be_written_means_the_interpreted_replay(tmp_path, monkeypatch):
    import errno
    import pathlib

    import cdoc_cli._replay.compiled as module

    cache = tmp_path / "cache"
    cache.mkdir(mode=0o700)
    real_access = os.access
    monkeypatch.setattr(module.os, "access", lambda path, mode, **kw: False
                        if Path(path) == cache and mode & os.W_OK else real_access(path, mode))
    function, why = module.compiled(_power(2), cache)
    assert function is None and "cannot be written" in why
    monkeypatch.setattr(module.os, "access", real_access)

    def read_only(self, missing_ok=False):  # as a read-only file system answers
        raise OSError(errno.EROFS, "Read-only file system", str(self))

    monkeypatch.setattr(pathlib.Path, "unlink", read_only)
    monkeypatch.setattr(module.os, "replace", lambda *a: read_only(Path(a[1])))
    function, why = module.compiled(_power(5), cache)
    assert function is None and "Read-only file system" in why


@needs_compiler
def test_a_compiler_that_never_finishes_is_stopped(tmp_path, monkeypatch):
    import cdoc_cli._replay.compiled as module

    hung = tmp_path / "hung-cc"
    pid_file = tmp_path / "child.pid"
    hung.write_text(f"#!/bin/sh\nsleep 600 &\necho $! > {pid_file}\nwait\n")
    hung.chmod(0o755)
    monkeypatch.setenv("CC", str(hung))
    monkeypatch.setattr(module, "COMPILE_TIMEOUT", 1.0)
    monkeypatch.setattr(module, "_HUNG", [])
    started = time.monotonic()
    function, why = module.compiled(_square(), tmp_path / "cache")
    assert function is None and "did not finish within 1 s" in why
    assert time.monotonic() - started < 30
    started = time.monotonic()  # once a run: the next compile is not tried
    function, again = module.compiled(_power(3), tmp_path / "cache")
    assert function is None and again == why and time.monotonic() - started < 0.9
    child = Path(f"/proc/{int(pid_file.read_text())}/stat")
    time.sleep(0.2)  # what the compiler started was killed too (gone, or a zombie)
    assert not child.exists() or child.read_text().split(") ")[1][0] in "ZX"


@needs_compiler
def test_a_second_compiled_run_on_a_folder_reuses_the_library(tmp_path):
    problem = zermelo_file(tmp_path, solver={"compile": "always"})
    out = tmp_path / "o"
    for _ in range(2):
        code, _, err = cdoc("montecarlo", problem, "--alpha", "0,10", "--samples", "50",
                            "--segments", "10", "--no-plots", "--out", out)
        assert code == 0, err
        assert "not compiled" not in err
    record = yaml.safe_load((out / "run.yaml").read_text())
    assert all(label.endswith("compiled") for label in record["compile"]["replays"].values())
    assert not list(out.rglob("*.so"))  # the cache lives outside results folders


# -- 2. links followed out of --out ------------------------------------------------------

@pytest.mark.parametrize("name", ["archive", ".cache", ".cdoc.lock", "sweep.csv"])
def test_no_link_in_out_is_followed(cli, tmp_path, name):
    out = tmp_path / "o"
    assert cli("solve", ZERMELO, "--alpha", "0", "--segments", "10", "--out", out)[0] == 0
    sentinel = tmp_path / "sentinel"
    sentinel.mkdir()
    (sentinel / "secret.txt").write_text("keep")
    target = sentinel if name in ("archive", ".cache") else sentinel / "secret.txt"
    link = out / name
    if link.is_dir():
        import shutil

        shutil.rmtree(link)
    elif link.exists():
        link.unlink()
    link.symlink_to(target)
    before = listing(sentinel)
    for extra in ([], ["--allow-other-files"]):
        code, _, err = cli("solve", ZERMELO, "--alpha", "10", "--segments", "10", "--out",
                           out, *extra)
        one_line_error(code, err)
        assert "--out" in err
    assert listing(sentinel) == before


def test_a_problem_folder_of_a_batch_that_is_a_link_is_refused(cli, tmp_path):
    config = tmp_path / "batch.yaml"
    config.write_text(yaml.safe_dump({"jobs": 1, "plots": False, "overrides": {
        "samples": 5, "segments": 10}, "problems": [{"file": str(ZERMELO), "alpha": [0]}]}))
    out = tmp_path / "batch"
    assert cli("batch", config, "--out", out)[0] == 0
    sentinel = tmp_path / "sentinel"
    sentinel.mkdir()
    import shutil

    shutil.copytree(out / "zermelo", sentinel / "zermelo")
    shutil.rmtree(out / "zermelo")
    (out / "zermelo").symlink_to(sentinel / "zermelo")
    before = listing(sentinel)
    code, _, err = cli("batch", config, "--out", out, "--alpha", "0,1")
    assert code == 2 and "symbolic link" in err, err
    assert listing(sentinel) == before


def test_diff_prints_no_linked_secret(tmp_path):
    secret = tmp_path / "secret.csv"
    secret.write_text("token\nhunter2-very-secret\n")
    old, new = tmp_path / "old", tmp_path / "new"
    for folder in (old, new):
        folder.mkdir()
        (folder / "sweep.csv").write_text("alpha,J\n0,1.0\n")
    (old / "leak.csv").write_text("token\nsomething\n")
    (new / "leak.csv").symlink_to(secret)
    (new / "passwd.csv").symlink_to("/etc/passwd")
    code, out, err = cdoc("diff", old, new)
    assert code == 1, err
    assert "hunter2" not in out + err and "root:" not in out + err
    assert "leak.csv: not compared -> a symbolic link" in out


# -- 3. users' files moved or deleted ----------------------------------------------------

def _manifest(out: Path) -> dict:
    return json.loads((out / ".cdoc-manifest.json").read_text())


def _forge(out: Path, change) -> None:
    """Edit the manifest as an attacker who knows its format would, checksum included."""
    from cdoc_cli._outputs.store import Manifest

    record = _manifest(out)
    manifest = Manifest(record["files"], record["tokens"])
    change(manifest)
    (out / ".cdoc-manifest.json").write_text(manifest.encode())


def test_a_hand_edited_manifest_makes_the_folder_foreign(cli, tmp_path):
    out = tmp_path / "o"
    assert cli("solve", ZERMELO, "--alpha", "0", "--segments", "10", "--out", out)[0] == 0
    (out / "notes.txt").write_text("mine")
    record = _manifest(out)
    record["files"]["notes.txt"] = [hashlib.sha256(b"mine").hexdigest()]
    (out / ".cdoc-manifest.json").write_text(json.dumps(record))
    before = listing(out)
    for extra in ([], ["--allow-other-files", "--force"]):
        code, _, err = cli("solve", ZERMELO, "--alpha", "10", "--segments", "10", "--out",
                           out, *extra)
        one_line_error(code, err)
        assert "does not verify" in err
    assert listing(out) == before


def test_a_forged_manifest_cannot_claim_a_file_it_has_not_seen(cli, tmp_path):
    out = tmp_path / "o"
    assert cli("solve", ZERMELO, "--alpha", "0", "--segments", "10", "--out", out)[0] == 0
    _forge(out, lambda m: m.files.update({
        "notes.txt": [hashlib.sha256(b"what the forger guessed").hexdigest()],
        "summary.png": [hashlib.sha256(b"an old figure").hexdigest()]}))
    (out / "notes.txt").write_text("the user's own notes")
    (out / "summary.png").write_bytes(b"the user's own figure")
    code, _, err = cli("solve", ZERMELO, "--alpha", "10", "--segments", "10", "--out", out)
    assert code == 2 and "changed since cdoc wrote them" in err, err
    code, _, err = cli("solve", ZERMELO, "--alpha", "10", "--segments", "10", "--out", out,
                       "--allow-other-files")
    assert code == 2 and "summary.png" in err  # cdoc would replace it: refused up front
    (out / "summary.png").unlink()
    code, _, err = cli("solve", ZERMELO, "--alpha", "10", "--segments", "10", "--out", out,
                       "--allow-other-files")
    assert code == 0, err
    assert (out / "notes.txt").read_text() == "the user's own notes"
    assert not list((out / "archive").rglob("notes.txt"))


def test_only_temporary_files_of_cdoc_runs_are_removed(cli, tmp_path):
    out = tmp_path / "o"
    assert cli("solve", ZERMELO, "--alpha", "0", "--segments", "10", "--out", out)[0] == 0
    token = "ab" * 16
    _forge(out, lambda m: m.tokens.append(token))  # a run that was killed mid-write
    leftover = out / f".sweep.csv.{token}.0.tmp"
    leftover.write_text("half a table")
    backup = out / ".run.yaml.previous.yaml"
    backup.write_text("my backup")
    look_alike = out / f".sweep.csv.{'cd' * 16}.0.tmp"  # a token no run recorded
    look_alike.write_text("not cdoc's")
    code, _, err = cli("solve", ZERMELO, "--alpha", "0", "--segments", "10", "--out", out,
                       "--allow-other-files")
    assert code == 0, err
    assert not leftover.exists()
    assert backup.read_text() == "my backup" and look_alike.read_text() == "not cdoc's"
    assert _manifest(out)["tokens"] == []  # a finished run leaves no token behind


def test_a_problem_cannot_take_the_batch_archive(cli, tmp_path):
    problem = zermelo_file(tmp_path, name="archive")
    config = tmp_path / "batch.yaml"
    config.write_text(yaml.safe_dump({"problems": [{"file": str(problem)}]}))
    code, _, err = cli("batch", config, "--out", tmp_path / "b")
    one_line_error(code, err)
    assert "problems[0].file" in err and "archive" in err
    assert not (tmp_path / "b").exists()


# -- 4. report.md and the terminal render nothing a title says ---------------------------

HOSTILE_TITLE = ("<script>alert(1)</script> <img src=x onerror=alert(2)> "
                 "[click](javascript:alert(3)) <!-- \n## forged heading\n"
                 "| forged | row |\n\x1b[31mred\x1b[0m *emphasis* `code` &amp;")


def test_report_md_renders_no_markup_from_a_title(cli, tmp_path):
    from markdown_it import MarkdownIt

    problem = zermelo_file(tmp_path, title=HOSTILE_TITLE)
    stuck = zermelo_file(tmp_path, name="stuck", title="<b>stuck</b>", solver={"max_iter": 2})
    config = tmp_path / "conf <i>x.yaml"
    config.write_text(yaml.safe_dump({"jobs": 1, "plots": False, "overrides": {
        "samples": 5, "segments": 10, "alpha": [0]},
        "problems": [{"file": str(problem)}, {"file": str(stuck), "refine": False}]}))
    code, out, err = cli("batch", config, "--out", tmp_path / "b")
    assert code == 1, err  # stuck does not solve
    report = (tmp_path / "b" / "report.md").read_text()
    assert "\x1b" not in report
    html = MarkdownIt("commonmark").enable("table").render(report)
    for raw in ("<script", "<img", "<!--", "<b>", "<i>", "href=\"javascript", "<em>",
                "<code>"):
        assert raw not in html, raw
    headings = [line for line in report.splitlines() if line.startswith("#")]
    assert len(headings) == 3  # the batch's, and one per problem: none forged
    assert html.count("<h2>") == 2 and "Not solved:" in report.split("## stuck")[1]
    assert "\x1b" not in out + err


def test_show_escapes_a_title(cli, tmp_path):
    problem = zermelo_file(tmp_path, title=HOSTILE_TITLE)
    code, out, err = cli("show", problem)
    assert code == 0, err
    assert "\x1b" not in out and "\\x1b[31mred" in out
    assert out.splitlines()[0].endswith("[zermelo]")  # the title's newlines stay on line 1


# -- 5. hangs and blow-ups ---------------------------------------------------------------

def test_a_fifo_as_a_cached_entry_is_recomputed(tmp_path):
    out = tmp_path / "o"
    args = ("solve", ZERMELO, "--alpha", "10", "--segments", "10", "--out", out)
    assert cdoc(*args)[0] == 0
    entry = next((out / ".cache").rglob("alpha_10.0.npz"))
    entry.unlink()
    os.mkfifo(entry)
    code, _, err = cdoc(*args, timeout=60)
    assert code == 0 and "is damaged" in err, err


@pytest.mark.parametrize("forgery", ["shapes", "status", "alpha"])
def test_a_forged_cache_entry_with_a_valid_checksum_is_solved_again(cli, tmp_path, forgery):
    import io

    from cdoc_cli._outputs.store import CACHE_MAGIC

    out = tmp_path / "o"
    args = ("solve", ZERMELO, "--alpha", "10", "--segments", "10", "--out", out)
    assert cli(*args)[0] == 0
    first = pd.read_csv(out / "sweep.csv")
    entry = next((out / ".cache").rglob("alpha_10.0.npz"))
    with np.load(io.BytesIO(entry.read_bytes().partition(b"\n")[2])) as data:
        arrays = dict(data)
    if forgery == "shapes":
        arrays["U"] = np.zeros((3, 7))
    elif forgery == "status":
        arrays["status"] = np.array("[blink]solved\x1b[2J")
    else:
        arrays["alpha"] = np.array(0.0)
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    payload = buffer.getvalue()
    entry.write_bytes(CACHE_MAGIC + hashlib.sha256(payload).hexdigest().encode() + b"\n"
                      + payload)
    code, out_text, err = cli(*args)
    assert code == 0 and "solving it again" in err and "\x1b" not in out_text + err, err
    assert pd.read_csv(out / "sweep.csv").J[0] == pytest.approx(first.J[0], abs=1e-12)


def test_a_folder_in_place_of_a_cached_entry_is_not_written_through(cli, tmp_path):
    out = tmp_path / "o"
    args = ("solve", ZERMELO, "--alpha", "10", "--segments", "10", "--out", out)
    assert cli(*args)[0] == 0
    entry = next((out / ".cache").rglob("alpha_10.0.npz"))
    entry.unlink()
    entry.mkdir()
    code, _, err = cli(*args)
    assert code == 0 and "is damaged" in err and "is not cached" in err, err
    assert entry.is_dir()


def test_a_fifo_as_a_table_or_baseline_does_not_block(tmp_path):
    old, new = tmp_path / "old", tmp_path / "new"
    for folder in (old, new):
        folder.mkdir()
        (folder / "a.csv").write_text("alpha,J\n0,1\n")
    os.mkfifo(new / "sweep.csv")
    (old / "sweep.csv").write_text("alpha,J\n0,1\n")
    code, out, err = cdoc("diff", old, new, timeout=60)
    assert code == 1 and "sweep.csv: not compared" in out, out + err


def test_diff_of_a_million_moved_values_is_bounded(tmp_path):
    old, new = tmp_path / "old", tmp_path / "new"
    rows = 1_000_000
    for folder, offset in ((old, 0.0), (new, 1.0)):
        folder.mkdir()
        pd.DataFrame({"sample": np.arange(rows), "J": np.arange(rows) + offset}).to_csv(
            folder / "montecarlo.csv", index=False)
    code, out, err = cdoc("diff", old, new, timeout=90)
    assert code == 1
    assert len(out.splitlines()) <= 52 and "1,000,000 moved" in err, err[-500:]


def test_draws_that_never_stop_end_at_a_bounded_horizon(tmp_path):
    problem = zermelo_file(
        tmp_path, name="never", time={"initial": 0.0, "final": {"guess": 1.0, "upper": 1e300},
                                      "stop": "x1 - 0.5 - (p - 10)^2"},
        states={"x1": {"initial": 0.0}, "x2": {"initial": 0.0}},
        dynamics={"x1": "cos(u)*(1 - x1)", "x2": "sin(u) + 0.3*sin(40*t)"},
        cost={"terminal": "0", "running": "1"},
        desensitize={"weights": {"p": 1.0}, "alpha": [0]},
        montecarlo={"samples": 40, "distribution": "uniform", "seed": 0},
        feedback=None)  # a closed loop needs a fixed final time
    out = tmp_path / "o"
    code, _, err = cdoc("montecarlo", problem, "--segments", "10", "--out", out, timeout=240)
    assert code in (0, 1), err
    table = pd.read_csv(out / "montecarlo.csv")
    assert set(table.status) <= {"ok", "no_stop", "diverged"}
    assert (table.status != "ok").any() and (table.status == "ok").any()


def test_a_replay_that_needs_endless_steps_is_stopped(tmp_path, monkeypatch):
    import cdoc_cli._replay.limits as limits
    from cdoc_cli.api import load

    monkeypatch.setattr(limits, "EVALUATIONS_BASE", 2_000)  # the mechanism, quickly
    monkeypatch.setattr(limits, "EVALUATIONS_PER_SEGMENT", 100)
    from cdoc_cli._replay.simulate import Replayer

    problem = load({"name": "stiff", "time": {"final": 1.0},
                    "states": {"x": {"initial": 1.0}, "v": {"initial": 0.0}},
                    "controls": {"u": {}},
                    "parameters": {"p": {"nominal": 0.0, "range": [-1, 1]}},
                    "dynamics": {"x": "v", "v": "-1e10*p^2*x + u"},
                    "cost": {"running": "u^2"}, "transcription": {"segments": 4}})
    study = problem.study
    mesh = study.mesh
    control = study.transcription.layout.control(np.zeros((1, mesh.points)))
    started = time.monotonic()
    replay, failed = Replayer(study.problem).run_each(control, np.array([[0.0, 1.0]]))
    assert time.monotonic() - started < 30
    assert list(failed) == [False, True] and np.isfinite(replay.J[0])


def test_a_replay_across_a_pole_of_the_cost_fails_fast():
    from cdoc_cli._replay.simulate import Replayer
    from cdoc_cli.api import load

    problem = load({"name": "pole", "time": {"final": 1.0},
                    "states": {"x": {"initial": 0.0}}, "controls": {"u": {}},
                    "parameters": {"p": {"nominal": 0.4, "range": [0.2, 0.8]}},
                    "dynamics": {"x": "p + 0*u"}, "cost": {"running": "1/(x - 0.5)^2 + u^2"},
                    "transcription": {"segments": 20}})
    study = problem.study
    control = study.transcription.layout.control(np.zeros((1, study.mesh.points)))
    started = time.monotonic()
    replay, failed = Replayer(study.problem).run_each(control, np.array([[0.4, 0.6, 0.7]]))
    assert time.monotonic() - started < 30  # the steps collapse at x = 0.5: stopped there
    assert list(failed) == [False, True, True]
    assert replay.J[0] == pytest.approx(20.0, rel=1e-9)  # 1/(0.4 t - 0.5)^2 from 0 to 1


@pytest.mark.parametrize("kind", ["tree", "chain", "many"])
def test_show_of_chained_definitions_is_bounded(tmp_path, kind):
    if kind == "tree":  # each definition used twice in the next: 2^40 leaves
        definitions = {"d0": "x2"} | {f"d{i}": f"d{i-1}*x1 + d{i-1}*u" for i in range(1, 41)}
        dynamics = {"x1": "cos(u) + p*d40", "x2": "sin(u)"}
    elif kind == "chain":  # 2000 levels: past Python's recursion limit
        definitions = {"d0": "x2"} | {f"d{i}": f"sin(cos(d{i-1}))" for i in range(1, 1000)}
        dynamics = {"x1": "cos(u) + p*d999", "x2": "sin(u)"}
    else:
        definitions = {"d0": "x2"} | {f"d{i}": f"d{i-1} + 1" for i in range(1, 25000)}
        dynamics = {"x1": "cos(u) + p*x2", "x2": "sin(u)"}
    problem = zermelo_file(tmp_path, definitions=definitions, dynamics=dynamics)
    code, out, err = cdoc("show", problem, timeout=90)
    if kind == "many":
        one_line_error(code, err)
        assert "definitions" in err and "1000" in err
        return
    assert code == 0, err[-2000:]
    assert len(out) < 300_000 and "Traceback" not in err
    if kind == "tree":
        assert "@40 = " in out or "@39 = " in out  # shared parts written once


def test_a_horizon_that_overflows_is_bad_input(cli, tmp_path):
    problem = zermelo_file(tmp_path, time={"initial": -1e308, "final": 1e308})
    code, _, err = cli("solve", problem)
    one_line_error(code, err)
    assert "time.final" in err and "overflows" in err


# -- 6. crashes and silent acceptance ----------------------------------------------------

@pytest.mark.parametrize("content, expected", [
    (b"", None), (b"alpha,J\n0,1,2,3\n1\n", "not a CSV table"),
    (b"alpha,J\n0,\xff\xfe\n", "not UTF-8"), ("folder", "a folder"),
])
def test_diff_reports_tables_it_cannot_read(tmp_path, content, expected):
    old, new = tmp_path / "old", tmp_path / "new"
    old.mkdir()
    new.mkdir()
    (old / "sweep.csv").write_text("alpha,J\n0,1\n")
    if content == "folder":
        (new / "sweep.csv").mkdir()
    else:
        (new / "sweep.csv").write_bytes(content)
    code, out, err = cdoc("diff", old, new)
    assert code == 1 and "Traceback" not in err, err
    if expected:
        assert expected in out, out


def test_diff_compares_infinities_exactly_and_skips_only_cdocs_archive(tmp_path):
    old, new = tmp_path / "old", tmp_path / "new"
    for folder, value in ((old, "inf"), (new, "-inf")):
        (folder / "archive").mkdir(parents=True)
        (folder / "archive" / "mine.csv").write_text(f"alpha,J\n0,{value}\n")
    code, out, _ = cdoc("diff", old, new)
    assert code == 1 and "archive/mine.csv row 0 (alpha=0) J: inf -> -inf" in out, out
    (new / "archive" / "mine.csv").write_text("alpha,J\n0,1e308\n")
    assert cdoc("diff", old, new)[0] == 1
    (new / "archive" / "mine.csv").write_text("alpha,J\n0,inf\n")
    assert cdoc("diff", old, new)[0] == 0


def test_diff_of_a_deep_tree_is_one_line(tmp_path):
    old, new = tmp_path / "old", tmp_path / "new"
    old.mkdir()
    deep = new
    for _ in range(100):
        deep = deep / "d"
    deep.mkdir(parents=True)
    code, _, err = cdoc("diff", old, new)
    one_line_error(code, err)
    assert "deep" in err


@pytest.mark.parametrize("args, where", [
    (["--rtol", "-1"], "--rtol"), (["--atol", "nan"], "--atol"),
])
def test_diff_refuses_bad_tolerances(cli, tmp_path, args, where):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    code, _, err = cli("diff", tmp_path / "b", tmp_path / "a", *args)
    one_line_error(code, err)
    assert where in err


def test_a_baseline_inside_out_is_refused(cli, tmp_path):
    config = tmp_path / "batch.yaml"
    config.write_text(yaml.safe_dump({"problems": [{"file": str(ZERMELO)}]}))
    out = tmp_path / "b"
    (out / "before").mkdir(parents=True)
    for baseline in (out, out / "before", tmp_path):
        code, _, err = cli("batch", config, "--out", out, "--baseline", baseline)
        one_line_error(code, err)
        assert "--baseline" in err
    assert sorted(p.name for p in out.iterdir()) == ["before"]


@pytest.fixture(scope="module")
def solved():
    from cdoc_cli.api import load

    problem = load(ZERMELO, alpha=[0.0], segments=10)
    return problem, problem.sweep()


@pytest.mark.parametrize("call, error, name", [
    (lambda p, s: p.montecarlo(s, samples=0), ValueError, "samples"),
    (lambda p, s: p.montecarlo(s, samples=-5), ValueError, "samples"),
    (lambda p, s: p.montecarlo(s, samples=10**9), ValueError, "samples"),
    (lambda p, s: p.montecarlo(s, samples=2.5), TypeError, "samples"),
    (lambda p, s: p.montecarlo(s, seed=-(2**70)), ValueError, "seed"),
    (lambda p, s: p.montecarlo(s, jobs="2"), TypeError, "jobs"),
    (lambda p, s: p.montecarlo(s, jobs=0), ValueError, "jobs"),
    (lambda p, s: p.check(s, times=0), ValueError, "times"),
    (lambda p, s: p.check(s, tolerance=-1.0), ValueError, "tolerance"),
    (lambda p, s: p.run("x", jobs="2"), TypeError, "jobs"),
    (lambda p, s: p.run("x", plots="yes"), TypeError, "plots"),
])
def test_api_arguments_are_checked_before_any_work(solved, call, error, name, tmp_path,
                                                   monkeypatch):
    monkeypatch.chdir(tmp_path)
    problem, sweep = solved
    with pytest.raises(error, match=name):
        call(problem, sweep)
    assert not (tmp_path / "x").exists()


def test_api_scheduler_without_dask_names_the_argument(solved, tmp_path, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "distributed" else real(name, *a))
    with pytest.raises(ValueError, match="scheduler.*dask"):
        solved[0].run(tmp_path / "x", scheduler="tcp://127.0.0.1:1")


def test_api_diff_checks_its_arguments(tmp_path):
    from cdoc_cli.api import diff

    (tmp_path / "a").mkdir()
    with pytest.raises(ValueError, match="baseline: no such folder"):
        diff(tmp_path / "a", tmp_path / "missing")
    with pytest.raises(ValueError, match="rtol"):
        diff(tmp_path / "a", tmp_path / "a", rtol=-1e-6)
    with pytest.raises(TypeError, match="results"):
        diff(3, tmp_path / "a")


# -- 7. the lock ---------------------------------------------------------------------------

def test_the_lock_is_removed_and_a_stale_one_taken_over(cli, tmp_path):
    out = tmp_path / "o"
    args = ("solve", ZERMELO, "--alpha", "0", "--segments", "10", "--out", out)
    assert cli(*args)[0] == 0
    assert not (out / ".cdoc.lock").exists()
    (out / ".cdoc.lock").write_text("999999999")  # a run killed with SIGKILL
    code, _, err = cli(*args)
    assert code == 0 and "took over the lock" in err and "999999999" in err, err
    assert not (out / ".cdoc.lock").exists()

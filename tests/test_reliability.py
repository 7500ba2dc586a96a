"""Hostile files and careless runs (issue 9): no code loaded or file touched outside --out,
no user file moved or deleted, one run per folder, damaged caches recomputed, limits that
hold, and failed Monte-Carlo draws recorded instead of raised.

The bad-input corpus (tests/bad_inputs/, run by test_bad_inputs.py) covers the malformed
files; this module covers what needs a folder, a process or a numerical failure."""

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml
from conftest import PROBLEMS

ZERMELO = PROBLEMS / "zermelo.yaml"
HERE = Path(__file__).parent
BLOWUP = HERE / "problems" / "blowup.yaml"
FREE_START = HERE / "problems" / "free_start.yaml"


def listing(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def zermelo_with(tmp_path: Path, name: str, change) -> Path:
    problem = yaml.safe_load(ZERMELO.read_text())
    change(problem)
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(problem))
    return path


# -- a problem file never loads code or writes outside --out ----------------------------

@pytest.mark.parametrize("option, value", [
    ("hsllib", "{sentinel}/libevil.so"), ("pardisolib", "{sentinel}/libevil.so"),
    ("output_file", "{sentinel}/notes.txt"), ("option_file_name", "{sentinel}/ipopt.opt"),
    ("linear_solver", "ma27"), ("linear_solver", "pardiso"),
])
def test_ipopt_options_that_name_files_or_libraries_are_refused(cli, tmp_path, option, value):
    sentinel = tmp_path / "sentinel"
    sentinel.mkdir()
    (sentinel / "notes.txt").write_text("the user's notes")
    before = listing(sentinel)
    path = zermelo_with(tmp_path, "hostile", lambda p: p.update(
        solver={"ipopt": {option: value.format(sentinel=sentinel)}}))
    for command in ("show", "solve", "sweep", "montecarlo", "check"):
        args = [command, path] + ([] if command == "show" else ["--out", tmp_path / "o"])
        code, out, err = cli(*args)
        assert code == 2, (command, err)
        assert f"solver.ipopt.{option}" in err and len(err.strip().splitlines()) == 1
        assert listing(sentinel) == before
        assert not (tmp_path / "o").exists()


def test_allowed_ipopt_options_still_pass_through(cli, tmp_path):
    path = zermelo_with(tmp_path, "tuned", lambda p: p.update(solver={"ipopt": {
        "mu_strategy": "adaptive", "linear_solver": "mumps", "acceptable_iter": 5,
        "bound_push": 1e-3}}))
    code, out, err = cli("solve", path, "--alpha", "0", "--out", tmp_path / "o")
    assert code == 0, err
    assert pd.read_csv(tmp_path / "o" / "sweep.csv").J[0] == pytest.approx(-2.7807536, abs=1e-6)


@pytest.mark.parametrize("kind", ["fifo", "device", "huge"])
def test_only_regular_files_of_bounded_size_are_read(cli, tmp_path, kind):
    if kind == "fifo":
        path = tmp_path / "problem.yaml"
        os.mkfifo(path)  # opening it would block until a writer comes
        expected = "is not a regular file"
    elif kind == "device":
        path, expected = Path("/dev/zero"), "is not a regular file"
    else:
        path = tmp_path / "problem.yaml"
        with open(path, "wb") as handle:
            handle.truncate(3 * 2**30)  # sparse: 3 GB that are never read
        expected = "larger than 1000000"
    code, _, err = cli("show", path)
    assert code == 2 and expected in err and len(err.strip().splitlines()) == 1


def test_a_large_state_count_is_refused_with_the_estimate(cli, tmp_path):
    # 10,000 states: refused from the file alone (the estimate), before any allocation.
    count = 10_000
    problem = {"name": "huge", "time": {"final": 1.0},
               "states": {f"x{i}": {"initial": 0.0} for i in range(count)},
               "controls": {"u": {}}, "parameters": {"p": {"nominal": 1.0, "range": [0, 2]}},
               "dynamics": {f"x{i}": "p*u" for i in range(count)},
               "cost": {"running": "u^2"}}
    path = tmp_path / "huge.yaml"
    path.write_text(yaml.safe_dump(problem))
    code, _, err = cli("show", path)
    assert code == 2
    assert "transcription: the NLP would have about" in err and "20,001 states per node" in err


def test_flat_sums_are_not_nesting(cli, tmp_path):
    terms = " + ".join(["0.01*x2"] * 60)
    path = zermelo_with(tmp_path, "flat", lambda p: p["dynamics"].update(x1=f"cos(u) + {terms}"))
    code, out, err = cli("show", path)
    assert code == 0, err


# -- cdoc never deletes or moves files it did not write ---------------------------------

COMMANDS = {
    "solve": ["solve", ZERMELO, "--alpha", "0"],
    "sweep": ["sweep", ZERMELO, "--alpha", "0,10", "--no-plots"],
    "montecarlo": ["montecarlo", ZERMELO, "--alpha", "0,10", "--samples", "5", "--no-plots"],
    "check": ["check", ZERMELO, "--alpha", "0", "--times", "2"],
    "frontier": ["frontier", ZERMELO, "--alpha", "0,100,1000", "--points", "2"],
    "compare": ["compare", ZERMELO, "--alpha", "0,10", "--samples", "5",
                "--methods", "costate,sensitivity-function"],
}


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_users_file_in_out_survives_every_command(cli, tmp_path, command):
    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_text("my notes")
    (out / "drafts").mkdir()
    (out / "drafts" / "figure.svg").write_text("<svg/>")
    mine = listing(out)
    code, _, err = cli(*COMMANDS[command], "--out", out)
    assert code == 2 and "--out" in err and "did not write (drafts, notes.txt)" in err
    assert listing(out) == mine  # refused: nothing created, not even a lock
    for extra in ([], ["--force"]):
        code, _, err = cli(*COMMANDS[command], "--out", out, "--allow-other-files", *extra)
        assert code == 0, err
        assert (out / "notes.txt").read_text() == "my notes"
        assert (out / "drafts" / "figure.svg").read_text() == "<svg/>"
    # Another run on the folder archives the earlier run's files, and only those.
    other = "1000" if command == "solve" else "0,1000"
    code, _, err = cli(*COMMANDS[command][:2], "--alpha", other, "--out", out,
                       "--allow-other-files", *COMMANDS[command][4:])
    assert code == 0, err
    assert "moved to" in err
    assert (out / "notes.txt").read_text() == "my notes"
    archived = [p for p in (out / "archive").rglob("*") if p.is_file()]
    assert archived and not [p for p in archived if p.name in ("notes.txt", "figure.svg")]


def test_batch_keeps_users_files_and_archives_another_batch(cli, tmp_path):
    out = tmp_path / "batch"

    def config(name, alphas):
        path = tmp_path / name
        path.write_text(yaml.safe_dump({"jobs": 1, "plots": False, "overrides": {"samples": 5},
                                        "problems": [{"file": str(ZERMELO), "alpha": alphas}]}))
        return path

    first, second = config("first.yaml", [0, 10]), config("second.yaml", [0, 100])
    assert cli("batch", first, "--out", out)[0] == 0
    summary = (out / "batch_summary.csv").read_text()
    (out / "README.txt").write_text("what this batch is")
    code, _, err = cli("batch", second, "--out", out)
    assert code == 2 and "README.txt" in err
    code, _, err = cli("batch", second, "--out", out, "--allow-other-files")
    assert code == 0, err
    archived = list((out / "archive").glob("*/batch_summary.csv"))
    assert len(archived) == 1 and archived[0].read_text() == summary  # not overwritten
    assert (out / "README.txt").read_text() == "what this batch is"


def test_a_sweep_never_moves_another_commands_subfolder(cli, tmp_path, monkeypatch):
    assert cli("frontier", ZERMELO, "--alpha", "0,100", "--points", "2")[0] == 0
    frontier = tmp_path / "results" / "zermelo" / "frontier"
    before = listing(frontier)
    assert cli("sweep", ZERMELO, "--alpha", "0", "--no-plots")[0] == 0
    code, _, err = cli("sweep", ZERMELO, "--alpha", "10", "--no-plots")
    assert code == 0 and "moved to" in err
    assert listing(frontier) == before


def test_the_working_folder_is_never_claimed(cli, tmp_path):
    (tmp_path / "problem-notes.md").write_text("notes")
    (tmp_path / ".git").mkdir()
    before = listing(tmp_path)
    for out in ("", "."):
        code, _, err = cli("solve", ZERMELO, "--out", out)
        assert code == 2 and "--out" in err and "did not write" in err
    assert listing(tmp_path) == before


def test_a_folder_cdoc_cannot_prove_it_wrote_is_refused_whole(cli, tmp_path):
    # A first-release folder (no manifest) and a manifest from before 0.5 (no checksums):
    # nothing in them is moved, replaced or deleted, even beside --allow-other-files.
    out = tmp_path / "old"
    out.mkdir()
    (out / "run.yaml").write_text("key: 0123456789abcdef\n")
    (out / "sweep.csv").write_text("alpha,status\n0,solved\n")
    before = listing(out)
    for extra in ([], ["--allow-other-files"]):
        code, _, err = cli("solve", ZERMELO, "--alpha", "0", "--out", out, *extra)
        assert code == 2 and "--out" in err and "run.yaml, sweep.csv" in err, err
        assert listing(out) == before
    (out / ".cdoc-manifest.json").write_text('{"written_by": "cdoc", "files": ["run.yaml", '
                                              '"sweep.csv"]}')
    before = listing(out)
    code, _, err = cli("solve", ZERMELO, "--alpha", "0", "--out", out, "--allow-other-files")
    assert code == 2 and "does not verify" in err and len(err.splitlines()) == 1
    assert listing(out) == before


def test_an_unwritable_out_is_one_line_naming_it(cli, tmp_path):
    code, _, err = cli("solve", ZERMELO, "--out", "/proc/cdoc-cannot-be-here")
    assert code == 2 and "--out" in err and len(err.strip().splitlines()) == 1
    assert "Traceback" not in err


# -- one run per folder -----------------------------------------------------------------

def _sweep(out: Path, alphas: str) -> list[str]:
    return [sys.executable, "-m", "cdoc_cli", "sweep", str(PROBLEMS / "lqr_a_stable.yaml"),
            "--segments", "300", "--alpha", alphas, "--no-plots", "--out", str(out)]


@pytest.mark.slow
def test_a_second_run_on_a_busy_folder_is_refused_and_nothing_is_lost(tmp_path):
    out = tmp_path / "shared"
    alphas = "0,1,2,5,10,20,50,100,200,500,1000,2000,5000,10000"
    first = subprocess.Popen(_sweep(out, alphas), stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not (out / "sweep.csv").exists() and time.monotonic() < deadline:
        time.sleep(0.02)
    second = subprocess.run(_sweep(out, "0,3"), capture_output=True, text=True)
    _, first_err = first.communicate(timeout=300)
    assert first.returncode == 0, first_err
    assert second.returncode == 2 and "in use by another cdoc run" in second.stderr
    table = pd.read_csv(out / "sweep.csv")
    assert len(table) == 14 and (table.status == "solved").all()
    assert yaml.safe_load((out / "run.yaml").read_text())["complete"] is True
    # Once the first is done, the second runs, and the first's results are archived whole.
    again = subprocess.run(_sweep(out, "0,3"), capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    archived = list((out / "archive").glob("*/sweep.csv"))
    assert len(archived) == 1 and len(pd.read_csv(archived[0])) == 14


# -- damaged caches ---------------------------------------------------------------------

@pytest.mark.parametrize("damage", ["truncated", "flipped", "empty"])
def test_a_damaged_cache_entry_is_recomputed(cli, tmp_path, damage):
    out = tmp_path / "o"
    assert cli("solve", ZERMELO, "--alpha", "10", "--out", out)[0] == 0
    first = pd.read_csv(out / "sweep.csv")
    entry = next((out / ".cache").rglob("alpha_10.0.npz"))
    data = entry.read_bytes()
    if damage == "truncated":
        entry.write_bytes(data[: len(data) // 2])
    elif damage == "flipped":
        middle = len(data) // 2
        entry.write_bytes(data[:middle] + bytes([data[middle] ^ 0x10]) + data[middle + 1:])
    else:
        entry.write_bytes(b"")
    code, _, err = cli("solve", ZERMELO, "--alpha", "10", "--out", out)
    assert code == 0, err
    assert "is damaged (" in err and "reused" not in err
    again = pd.read_csv(out / "sweep.csv")
    assert again.J[0] == pytest.approx(first.J[0], abs=1e-12)
    code, _, err = cli("solve", ZERMELO, "--alpha", "10", "--out", out)
    assert code == 0 and "reused 1 cached" in err and "is damaged (" not in err


# -- resource limits --------------------------------------------------------------------

def test_jobs_are_capped_at_the_cores(cli, tmp_path):
    cores = len(os.sched_getaffinity(0))
    code, _, err = cli("montecarlo", ZERMELO, "--alpha", "0,10", "--samples", "5", "--no-plots",
                       "--jobs", "256", "--out", tmp_path / "o")
    assert code == 0, err
    assert f"--jobs 256 is more than the {cores} core(s) here: using {cores}" in err


class _FakeScheduler:
    """A loopback server that accepts connections and then says nothing (or HTTP)."""

    def __init__(self, reply: bytes | None):
        self.server = socket.socket()
        self.server.bind(("127.0.0.1", 0))
        self.server.listen(8)
        self.server.settimeout(30)
        self.reply, self.connections = reply, []
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    @property
    def address(self) -> str:
        return f"tcp://127.0.0.1:{self.server.getsockname()[1]}"

    def _serve(self):
        try:
            while True:
                connection, _ = self.server.accept()
                self.connections.append(connection)
                if self.reply is not None:
                    connection.recv(4096)
                    connection.sendall(self.reply)
        except OSError:
            return

    def close(self):
        for connection in self.connections:
            connection.close()
        self.server.close()


@pytest.mark.parametrize("reply, expected", [
    (None, "no dask scheduler answered"),
    (b"HTTP/1.1 200 OK\r\nContent-Length: 5\r\n\r\nhello", "does not speak the dask protocol"),
])
def test_an_unanswering_scheduler_is_refused_before_the_sweep(cli, tmp_path, reply, expected):
    pytest.importorskip("distributed")
    fake = _FakeScheduler(reply)
    try:
        code, out, err = cli("montecarlo", ZERMELO, "--samples", "5", "--out", tmp_path / "o",
                             "--backend", "dask", "--scheduler", fake.address)
    finally:
        fake.close()
    assert code == 2 and expected in err and "--scheduler" in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()  # refused before anything was solved or written


def _children(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.append(int(entry.name))
    return found


def _alive(pid: int) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_workers_end_with_a_killed_parent(tmp_path):
    command = [sys.executable, "-m", "cdoc_cli", "montecarlo", str(ZERMELO), "--samples",
               "400000", "--jobs", "2", "--oversubscribe", "--no-plots", "--out",
               str(tmp_path / "o")]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    workers = []
    while time.monotonic() < deadline and process.poll() is None:
        workers = [c for c in _children(process.pid) if b"loky" in
                   (Path("/proc") / str(c) / "cmdline").read_bytes()]
        if len(workers) >= 2:
            break
        time.sleep(0.05)
    assert len(workers) >= 2, "the Monte-Carlo workers never started"
    time.sleep(1.0)  # let them take their tasks
    every = workers + [g for w in workers for g in _children(w)]
    others = [c for c in _children(process.pid) if c not in workers]
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and any(_alive(p) for p in every + others):
        time.sleep(0.1)
    assert not [p for p in every + others if _alive(p)], "workers outlived their parent"


# -- Monte-Carlo and check never crash on a bad draw ------------------------------------

@pytest.mark.slow
def test_failed_draws_are_recorded_and_the_rest_written(cli, tmp_path):
    # x' = p x^2 + u blows up before tf for large p; sqrt(p - 0.35) is NaN for small p.
    out = tmp_path / "o"
    code, _, err = cli("montecarlo", BLOWUP, "--out", out)
    assert code == 1
    assert "Traceback" not in err
    assert "did not replay" in err.strip().splitlines()[-1]
    samples = pd.read_csv(out / "montecarlo.csv")
    assert set(samples.status) == {"ok", "diverged", "nan_cost"}
    assert samples[samples.status == "ok"].J.notna().all()
    assert samples[samples.status != "ok"].J.isna().all()
    assert (samples[samples.status == "nan_cost"].p < 0.35).all()
    summary = pd.read_csv(out / "montecarlo_summary.csv")
    assert (summary.status == "solved").all() and summary.J_std.notna().all()
    ok = samples[(samples.alpha == 0) & (samples.status == "ok")].J
    assert summary.draws_ok[0] == len(ok) and summary.draws_failed[0] == 40 - len(ok)
    assert summary.J_mean[0] == pytest.approx(ok.mean(), rel=1e-12)
    # Each alpha's draws are the same, and they fail the same way.
    by_alpha = samples.pivot(index="sample", columns="alpha", values="status")
    assert (by_alpha[0.0] == by_alpha[1.0]).all()
    assert (out / "montecarlo_trajectories.png").exists()


def test_a_free_initial_state_replays_from_the_solved_one(cli, tmp_path):
    code, _, err = cli("montecarlo", FREE_START, "--out", tmp_path / "mc", "--no-plots")
    assert code == 0, err
    summary = pd.read_csv(tmp_path / "mc" / "montecarlo_summary.csv")
    # The nominal replay reproduces the solve: it started where the solution starts.
    assert ((summary.J_replay_nominal - summary.J_nominal).abs() < 1e-8).all()
    code, _, err = cli("check", FREE_START, "--out", tmp_path / "check")
    assert code == 0, err
    frame = pd.read_csv(tmp_path / "check" / "check.csv")
    assert frame.passed.all() and frame.rel_error.max() < 1e-6
    method = tmp_path / "sf.yaml"
    problem = yaml.safe_load(FREE_START.read_text())
    problem["desensitize"]["method"] = "sensitivity-function"
    method.write_text(yaml.safe_dump(problem))
    code, _, err = cli("sweep", method, "--out", tmp_path / "sf", "--no-plots")
    assert code == 0, err
    assert pd.read_csv(tmp_path / "sf" / "sweep.csv").mu0_a.notna().all()


def test_check_fails_when_a_comparison_cannot_be_made(cli, tmp_path, monkeypatch):
    import cdoc_cli._studies.verify as verify

    real = verify._replay_each

    def no_replay(*args):
        return real(*args) * float("nan")

    monkeypatch.setattr(verify, "_replay_each", no_replay)
    code, out, err = cli("check", ZERMELO, "--alpha", "0", "--times", "2", "--out",
                         tmp_path / "o")
    assert code == 1 and "Traceback" not in err
    assert "co-state check(s) failed" in err
    frame = pd.read_csv(tmp_path / "o" / "check.csv")
    assert not frame.passed.any()


def test_a_title_with_broken_mathtext_still_gets_its_figures(cli, tmp_path):
    path = zermelo_with(tmp_path, "title", lambda p: p.update(title=r"cost $\frac{ and $5"))
    code, _, err = cli("sweep", path, "--alpha", "0,10", "--out", tmp_path / "o")
    assert code == 0, err
    assert (tmp_path / "o" / "summary.png").stat().st_size > 1000


def test_a_batch_sets_every_override_a_command_line_can(tmp_path):
    # The budgets and the loop, like the mesh keys: for every problem under `overrides`,
    # for one in its entry (which wins), and a refused value names where it was written.
    import cdoc_cli as cdoc
    from cdoc_cli.errors import InputError

    path = tmp_path / "run.yaml"
    config = {"overrides": {"max_seconds": 30, "max_nodes": 500, "loop": "open"},
              "problems": [{"file": str(ZERMELO)},
                           {"file": str(ZERMELO.parent / "lqr_b.yaml"), "max_nodes": 300}]}
    path.write_text(yaml.safe_dump(config))
    zermelo, lqr_b = (problem.spec for problem in cdoc.load_batch(path).problems)
    assert (zermelo.transcription.max_seconds, zermelo.transcription.max_nodes) == (30, 500)
    assert (lqr_b.transcription.max_seconds, lqr_b.transcription.max_nodes) == (30, 300)
    assert zermelo.montecarlo.loop == lqr_b.montecarlo.loop == "open"
    for where, change in [("overrides.max_seconds", {"max_seconds": -1}),
                          ("problems[1].loop", {"loop": "sideways"})]:
        broken = {**config, "overrides": dict(config["overrides"]),
                  "problems": [dict(entry) for entry in config["problems"]]}
        (broken["overrides"] if where.startswith("overrides") else
         broken["problems"][1]).update(change)
        path.write_text(yaml.safe_dump(broken))
        with pytest.raises(InputError) as refused:
            cdoc.load_batch(path)
        assert str(refused.value).startswith(f"{path}: {where}:"), str(refused.value)


def test_batch_override_errors_name_the_configuration(cli, tmp_path):
    path = tmp_path / "run.yaml"
    path.write_text(yaml.safe_dump({"overrides": {"segments": 0},
                                    "problems": [{"file": str(ZERMELO)}]}))
    code, _, err = cli("batch", path)
    assert code == 2 and f"{path}: overrides.segments" in err
    path.write_text(yaml.safe_dump({"problems": [{"file": str(ZERMELO), "degree": 99}]}))
    code, _, err = cli("batch", path)
    assert code == 2 and f"{path}: problems[0].degree" in err
    code, _, err = cli("batch", path, "--degree", "0")
    assert code == 2 and "command line: --degree" in err


def test_a_node_budget_ends_refinement_with_its_reason_and_the_sweep_goes_on(cli, tmp_path):
    # issue 23, item 3: past transcription.max_nodes the row keeps its best numbers, says
    # why, and the next alpha is solved
    out = tmp_path / "nodes"
    code, _, err = cli("sweep", ZERMELO, "--alpha", "0,100", "--tolerance", "1e-11",
                       "--max-nodes", "90", "--out", out, "--no-plots")
    assert code == 1, err
    sweep = pd.read_csv(out / "sweep.csv")
    assert list(sweep["alpha"]) == [0, 100]
    assert set(sweep["status"]) == {"inaccurate"}
    assert sweep["message"].str.contains("transcription.max_nodes").all()
    assert (sweep["nodes"] <= 90).all()
    assert sweep["J"].iloc[0] == pytest.approx(-2.7807536, rel=1e-6)  # its best numbers


def test_a_time_budget_stops_ipopt_and_says_so(cli, tmp_path):
    out = tmp_path / "time"
    code, _, err = cli("sweep", ZERMELO, "--alpha", "0,100", "--max-seconds", "1e-4",
                       "--out", out, "--no-plots")
    assert code == 1, err
    sweep = pd.read_csv(out / "sweep.csv")
    assert list(sweep["alpha"]) == [0, 100] and set(sweep["status"]) == {"time_limit"}
    assert sweep["message"].str.contains("transcription.max_seconds").all()
    code, _, err = cli("sweep", ZERMELO, "--max-seconds", "0", "--out", tmp_path / "x")
    assert code == 2 and "--max-seconds" in err and "\n" not in err.strip()


def test_a_long_refinement_reports_its_passes(cli, tmp_path, monkeypatch):
    # issue 23: "solving 1 alpha: 0/1 in 90 s" said nothing; past PROGRESS_AFTER seconds
    # of an alpha each refinement pass is a note (here from the first second on)
    import cdoc_cli._numerics.refinement as refinement

    monkeypatch.setattr(refinement, "PROGRESS_AFTER", 0.0)
    code, _, err = cli("solve", ZERMELO, "--alpha", "0", "--tolerance", "1e-9",
                       "--out", tmp_path / "o")
    assert code == 0, err
    assert "zermelo: alpha=0: refined to " in err and "estimate" in err


def test_a_warm_start_past_its_iteration_cap_is_retried_cold(monkeypatch):
    # issue 23: a warm start that needs many more iterations than its neighbours would
    # is given up (WARM_MAX_ITER) and the alpha solved cold, to the same optimum
    import cdoc_cli._numerics.nlp_policy as policy
    from cdoc_cli._model.spec import Overrides, load_spec, resolve
    from cdoc_cli._studies.study import Study

    def zermelo():
        return Study(resolve(load_spec(ZERMELO), Overrides(alpha=[0.0, 100.0],
                                                           segments=10), str(ZERMELO)))

    reference = zermelo().sweep([0.0, 100.0])
    monkeypatch.setattr(policy, "WARM_MAX_ITER", 1)
    capped = zermelo()
    first = capped.solve(0.0)
    warm = capped.transcription_on(capped.nlp_mesh(first)).solve(100.0, warm=first)
    assert warm.status == "max_iter" and warm.iterations <= 1  # the capped warm start
    again = capped.sweep([0.0, 100.0])
    assert [s.status for s in again] == ["solved", "solved"]
    assert again[1].J == pytest.approx(reference[1].J, rel=1e-8)

"""The results folder: cdoc's own files only, one run at a time, nothing half-written.

- Ownership. A folder keeps a manifest (`.cdoc-manifest.json`) of every file cdoc wrote
  in it, recorded before the file is written. cdoc moves or replaces only files on that
  list; anything else in the folder (a user's notes, another command's subfolder) is
  never touched. A folder holding files cdoc did not write is refused, unless the user
  allows it (`--allow-other-files`), and then those files stay as they are.
- Keys. A folder holds the results of one resolved run (problem after the command-line
  overrides, mesh, solver options); its key is kept in `run.yaml`. A run with another
  key first moves the earlier run's files (those on the manifest) to `archive/<key>/`.
- Lock. A run holds an exclusive lock on the folder (`.cdoc.lock`) from its claim to
  its end; a second run on a busy folder is refused, never interleaved.
- Cache. Every solved alpha is cached under `.cache/<solution key>/` with a checksum;
  an entry that does not verify (truncated, flipped, empty) is recomputed, with a note.
- Writes go to a temporary file in the same folder, are fsynced, then renamed.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml

from . import __version__
from .collocation import Mesh
from .errors import InputError
from .transcribe import Solution

CACHE = ".cache"
ARCHIVE = "archive"
RUN_FILE = "run.yaml"
REPORT_FILE = "report.md"  # a batch's one-page summary (report.py)
MANIFEST = ".cdoc-manifest.json"
LOCK = ".cdoc.lock"
CACHE_MAGIC = b"cdoc-cache 3 "  # 3: a solution carries its mesh, dJ/dp and error estimate
HARMLESS = frozenset({".gitkeep"})  # a marker that keeps an empty folder in git

# What the first release wrote before it kept a manifest: adopted in a folder whose
# run.yaml carries a key, so an upgrade does not turn a user's results into strangers.
_LEGACY_NAMES = frozenset({
    RUN_FILE, "sweep.csv", "trajectory.csv", "montecarlo.csv", "montecarlo_summary.csv",
    "check.csv", "compare.csv", "frontier.csv", "batch_summary.csv", "summary.png",
    "trajectories.png", "mu2.png", "controls.png", "montecarlo.png", "cost.png",
    "tradeoff.png", "montecarlo_trajectories.png", "compare.png", "frontier.png",
})


def run_key(resolved: dict) -> str:
    """A short stable hash of the resolved problem and options."""
    text = json.dumps(resolved, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def solution_key(spec) -> str:
    """What a cached solution depends on: the resolved problem but its title, Monte-Carlo
    settings and name, and the cdoc version."""
    data = spec.model_dump(mode="json", exclude={"title", "montecarlo", "name"})
    return run_key({"problem": data, "cdoc": __version__})


def folder_key(spec) -> str:
    """What a results folder holds: the whole resolved problem, and the cdoc version."""
    return run_key({"problem": spec.model_dump(mode="json"), "cdoc": __version__})


def claim_folder(root: Path, key: str, solution_key: str | None = None, force: bool = False,
                 allow_other_files: bool = False,
                 note: Callable[[str], None] | None = None) -> ResultsFolder:
    """Claim (and lock) an output folder for `key`, saying through `note` where another
    run's files went; with `solution_key`, the folder also caches solved alphas."""
    note = note or (lambda message: None)
    folder = ResultsFolder(Path(root), key, solution_key, force, allow_other_files,
                           note).claim()
    if folder.archived_to is not None:
        note(f"earlier results of another run moved to {folder.archived_to}")
    return folder


def _fsync(path: Path, directory: bool = False) -> None:
    fd = os.open(path, os.O_RDONLY | (os.O_DIRECTORY if directory else 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_atomic(path: Path, writer: Callable[[Path], None]) -> None:
    """Write through a temporary file in the same folder, fsync it, rename over `path`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.",
                                         suffix=path.suffix)
    os.close(handle)
    temporary = Path(temporary)
    try:
        writer(temporary)
        os.chmod(temporary, 0o644)  # mkstemp makes 0600; results are meant to be shared
        _fsync(temporary)
        os.replace(temporary, path)
        _fsync(path.parent, directory=True)
    finally:
        if temporary.exists():
            temporary.unlink()


def write_text(path: Path, text: str) -> None:
    write_atomic(path, lambda p: p.write_text(text, encoding="utf-8"))


def read_key(folder: Path) -> str | None:
    try:
        # cdoc's own file, read with libyaml where PyYAML has it (4x faster)
        loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
        data = yaml.load((folder / RUN_FILE).read_text(encoding="utf-8"), Loader=loader)  # noqa: S506
    except (OSError, yaml.YAMLError, ValueError):
        return None
    return data.get("key") if isinstance(data, dict) else None


def read_manifest(folder: Path) -> set[str] | None:
    """The files cdoc wrote in `folder` (relative paths), or None where it keeps no list."""
    try:
        data = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
        return {str(name) for name in data["files"]}
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _all_files(directory: Path, root: Path) -> list[str]:
    return [str(p.relative_to(root)) for p in directory.rglob("*") if not p.is_dir()]


def _legacy_files(folder: Path) -> set[str]:
    """Files of a first-release results folder (no manifest, a keyed run.yaml)."""
    if read_key(folder) is None:
        return set()
    owned = {name for name in _LEGACY_NAMES if (folder / name).is_file()}
    for directory in (CACHE, ARCHIVE):
        if (folder / directory).is_dir():
            owned |= set(_all_files(folder / directory, folder))
    return owned


# write_atomic's temporary name: "." + name + "." + 8 random characters + suffix.
_LEFTOVER = re.compile(r"\.(?P<base>.+)\.[A-Za-z0-9_]{8}(?P<suffix>\.[^./]*)?")


def _owned(name: str, owned: set[str]) -> bool:
    """Whether the relative path `name` is cdoc's: on the list, or the temporary file of a
    write to a file on the list."""
    if name in owned:
        return True
    parent, _, base = name.rpartition("/")
    match = _LEFTOVER.fullmatch(base)
    if match is None:
        return False
    target = f"{parent}/{match['base']}" if parent else match["base"]
    return target in owned and (match["suffix"] or "") == Path(match["base"]).suffix


def is_cdoc_folder(path: Path) -> bool:
    return path.is_dir() and (path / MANIFEST).is_file()


class ResultsFolder:
    """One run's output folder: claimed for one key, locked while the run lasts.

    Output files belong to the folder key (the whole resolved run); cached solutions
    live under `.cache/<solution key>/` and survive archiving, since their key already
    says what they are the solution of. Use as a context manager, or call `release`.
    """

    def __init__(self, folder: Path, key: str, solution_key: str | None = None,
                 force: bool = False,
                 allow_other_files: bool = False, note: Callable[[str], None] | None = None):
        self.folder = Path(folder)
        self.key = key
        self.solution_key = solution_key
        self.force = force
        self.allow_other_files = allow_other_files
        self.note = note or (lambda message: None)
        self.archived_to: Path | None = None
        self.files: set[str] = set()
        self._lock = None

    # -- claiming ---------------------------------------------------------------------

    def claim(self) -> ResultsFolder:
        """Make the folder ours: refuse other files, lock, archive another run's outputs."""
        folder = self.folder
        if str(folder).strip() == "":
            raise InputError("command line", "--out", "an empty path is not a folder")
        if folder.exists() and not folder.is_dir():
            raise InputError("command line", "--out", f"{folder} exists and is not a folder")
        self._refuse_other_files()  # before anything is created in the folder
        try:
            folder.mkdir(parents=True, exist_ok=True)
            self._acquire_lock()
            self.files = read_manifest(folder) or _legacy_files(folder)
            self._save_manifest()
            previous = read_key(folder)
            outputs = sorted(name for name in self.files
                             if "/" not in name and name not in (MANIFEST, LOCK)
                             and (folder / name).is_file())
            if outputs and previous != self.key:
                self.archived_to = self._archive(outputs, previous or "unknown")
            self._remove_leftovers()
            if self.solution_key is not None:
                (folder / CACHE / self.solution_key).mkdir(parents=True, exist_ok=True)
        except OSError as error:
            self.release()
            raise InputError("command line", "--out", f"{folder}: {error.strerror or error}") \
                from None
        return self

    def _refuse_other_files(self) -> None:
        folder = self.folder
        if not folder.is_dir() or self.allow_other_files:
            return
        owned = read_manifest(folder)
        if owned is None:
            owned = _legacy_files(folder)
        owned |= {MANIFEST, LOCK}
        strangers = []
        for entry in sorted(folder.iterdir()):
            name = entry.name
            if _owned(name, owned) or is_cdoc_folder(entry) or name in HARMLESS:
                continue
            if entry.is_dir() and name in (CACHE, ARCHIVE) and \
                    all(_owned(f, owned) for f in _all_files(entry, folder)):
                continue
            strangers.append(name)
        if strangers:
            shown = ", ".join(strangers[:3]) + (", ..." if len(strangers) > 3 else "")
            raise InputError("command line", "--out", f"{folder} holds {len(strangers)} "
                             f"file(s) cdoc did not write ({shown}); choose an empty or new "
                             "folder, or pass --allow-other-files to write beside them "
                             "(cdoc never moves or deletes them)")

    def _remove_leftovers(self) -> None:
        """Temporary files of writes that a killed run left (ours by their names)."""
        candidates = [p for p in self.folder.iterdir() if p.is_file()]
        if (self.folder / CACHE).is_dir():
            candidates += [p for p in (self.folder / CACHE).rglob(".*") if p.is_file()]
        for path in candidates:
            name = str(path.relative_to(self.folder))
            if name not in self.files and _owned(name, self.files):
                path.unlink()

    def _acquire_lock(self) -> None:
        import fcntl

        handle = open(self.folder / LOCK, "a+", encoding="utf-8")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "unknown"
            handle.close()
            raise InputError("command line", "--out", f"{self.folder} is in use by another "
                             f"cdoc run (pid {holder}); wait for it to finish or choose "
                             "another folder") from None
        handle.seek(0)
        handle.truncate()
        handle.write(str(os.getpid()))
        handle.flush()
        self._lock = handle
        self.files.add(LOCK)

    def release(self) -> None:
        """Let the next run have the folder (also when the process ends)."""
        if self._lock is not None:
            self._lock.close()  # closing the descriptor drops the flock
            self._lock = None

    def __enter__(self) -> ResultsFolder:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def _save_manifest(self) -> None:
        self.files |= {MANIFEST, LOCK}
        record = {"written_by": "cdoc", "files": sorted(self.files)}
        write_text(self.folder / MANIFEST, json.dumps(record, indent=1) + "\n")

    def _archive(self, names: list[str], previous: str) -> Path:
        """Move the earlier run's files (and only those) to archive/<previous key>/."""
        target = self.folder / ARCHIVE / previous
        suffix = 1
        while target.exists():
            suffix += 1
            target = self.folder / ARCHIVE / f"{previous}-{suffix}"
        relative = target.relative_to(self.folder)
        self.files |= {f"{relative}/{name}" for name in names}
        self._save_manifest()  # the new places are ours before anything moves
        target.mkdir(parents=True)
        for name in names:
            shutil.move(str(self.folder / name), str(target / name))
            self.files.discard(name)
        self._save_manifest()
        return target

    # -- writing ----------------------------------------------------------------------

    def path(self, name: str) -> Path:
        """Where the file `name` goes; it is recorded as cdoc's before it is written."""
        if name not in self.files:
            self.files.add(name)
            self._save_manifest()
        return self.folder / name

    # -- cache of solutions -----------------------------------------------------------

    def _solution_name(self, alpha: float) -> str:
        return f"{CACHE}/{self.solution_key}/alpha_{float(alpha)!r}.npz"

    def load_solution(self, alpha: float) -> Solution | None:
        """The cached solution of `alpha`, or None: none cached, --force, or damaged (then
        with a note; the caller recomputes it)."""
        path = self.folder / self._solution_name(alpha)
        if self.force or not path.exists():
            return None
        try:
            raw = path.read_bytes()
            header, _, payload = raw.partition(b"\n")
            if not header.startswith(CACHE_MAGIC) or \
                    header[len(CACHE_MAGIC):].decode() != hashlib.sha256(payload).hexdigest():
                raise ValueError("checksum does not match")
            with np.load(io.BytesIO(payload), allow_pickle=False) as data:
                mesh = Mesh(data["breakpoints"], data["degrees"])
                return Solution(
                    alpha=float(data["alpha"]), status=str(data["status"]), mesh=mesh,
                    Z=data["Z"], U=data["U"], J=float(data["J"]), J_s=float(data["J_s"]),
                    sensitivity=float(data["sensitivity"]),
                    iterations=int(data["iterations"]), solve_s=float(data["solve_s"]),
                    n=int(data["n"]), mu0=data["mu0"],
                    error_estimate=float(data["error_estimate"]),
                    return_status=str(data["return_status"]), message=str(data["message"]),
                    from_cache=True,
                    warm={"x": data["warm_x"], "lam_x": data["warm_lam_x"],
                          "lam_g": data["warm_lam_g"]})
        except Exception as error:  # anything a damaged file can raise: recompute
            self.note(f"cached solution of alpha={alpha:g} is damaged ({error}); solving "
                      "it again")
            return None

    def save_solution(self, solution: Solution) -> None:
        buffer = io.BytesIO()
        np.savez(buffer, alpha=solution.alpha, status=solution.status, Z=solution.Z,
                 U=solution.U, breakpoints=solution.mesh.boundaries,
                 degrees=solution.mesh.degrees, n=solution.n, mu0=solution.mu0,
                 error_estimate=solution.error_estimate,
                 J=solution.J, J_s=solution.J_s,
                 sensitivity=solution.sensitivity, iterations=solution.iterations,
                 solve_s=solution.solve_s, return_status=solution.return_status,
                 message=solution.message,
                 **{f"warm_{key}": np.asarray(solution.warm.get(key, np.zeros(0)),
                                              dtype=float).ravel()
                    for key in ("x", "lam_x", "lam_g")})
        payload = buffer.getvalue()
        header = CACHE_MAGIC + hashlib.sha256(payload).hexdigest().encode() + b"\n"
        write_atomic(self.path(self._solution_name(solution.alpha)),
                     lambda p: p.write_bytes(header + payload))

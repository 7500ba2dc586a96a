"""The results folder: cdoc's own files only, one run at a time, nothing half-written,
nothing through a link.

- Ownership. A folder keeps a manifest (`.cdoc-manifest.json`) of every file cdoc wrote
  in it with the sha256 of its content, recorded before the file appears under its name,
  and a checksum of the manifest itself. cdoc moves or replaces only a file on that list
  whose content is still what cdoc wrote; anything else (a user's notes, a file the user
  changed, another command's subfolder) is never touched. A folder holding such files is
  refused, unless the user allows it (`--allow-other-files`), and then they stay as they
  are. A manifest that does not verify (edited, damaged, from cdoc < 0.5) makes the whole
  folder foreign: it is refused, and nothing in it is moved or deleted.
- Links. Nothing below the folder is read or written through a symbolic link (safefs): a
  linked `archive/`, `.cache/`, lock or output is refused with one line naming --out.
- Keys. A folder holds the results of one resolved run (problem after the command-line
  overrides, mesh, solver options); its key is kept in `run.yaml`. A run with another
  key first moves the earlier run's files (those on the manifest) to `archive/<key>/`.
- Lock. A run holds an exclusive lock on the folder (`.cdoc.lock`) from its claim to its
  end, and removes it then; a second run on a busy folder is refused, never interleaved;
  the lock a killed run left is taken over, with a note.
- Cache. Every solved alpha is cached under `.cache/<solution key>/` with a checksum;
  an entry that does not verify (truncated, flipped, empty, not a regular file) is
  recomputed, with a note.
- Writes go to a temporary file in the same folder, named with the run's random token
  (recorded in the manifest before any is made, so a killed run's leftovers are known as
  cdoc's and nothing else is), are fsynced, then renamed.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import secrets
import stat
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .._numerics.layout import Layout
from .._numerics.mesh import Mesh
from .._numerics.solution import Solution
from .._version import __version__
from ..errors import InputError
from ..safefs import (
    READ_FLAGS,
    UnsafePath,
    check_inside,
    file_digest,
    kind,
    make_folders,
    read_regular,
    walk_files,
)

CACHE = ".cache"
ARCHIVE = "archive"
RUN_FILE = "run.yaml"
REPORT_FILE = "report.md"  # a batch's one-page summary (report.py)
MANIFEST = ".cdoc-manifest.json"
LOCK = ".cdoc.lock"
CACHE_MAGIC = b"cdoc-cache 3 "  # 3: a solution carries its mesh, dJ/dp and error estimate
HARMLESS = frozenset({".gitkeep"})  # a marker that keeps an empty folder in git
MANIFEST_FORMAT = 2  # 2: files with their sha256, run tokens, a checksum of the whole
MAX_MANIFEST_BYTES = 32_000_000
MAX_RUN_FILE_BYTES = 1_000_000
MAX_CACHE_BYTES = 512_000_000
# What cdoc writes at the top of a results folder: a file of another's by one of these
# names is refused even beside --allow-other-files, since the run would replace it.
OUTPUT_NAMES = frozenset({
    RUN_FILE, REPORT_FILE, "sweep.csv", "trajectory.csv", "montecarlo.csv",
    "montecarlo_summary.csv", "check.csv", "compare.csv", "frontier.csv",
    "batch_summary.csv", "summary.png", "trajectories.png", "mu2.png", "controls.png",
    "montecarlo.png", "cost.png", "tradeoff.png", "montecarlo_trajectories.png",
    "compare.png", "frontier.png", "closedloop.csv", "closedloop_summary.csv", "gains.csv",
    "closedloop.png", "effort.png", "gains.png", "limits.png",
})
_STATUS = re.compile(r"[a-z][a-z_]{0,39}")  # solved, inaccurate, max_iter, ...
_KEY = re.compile(r"[0-9a-f]{16}")
_TOKEN = re.compile(r"[0-9a-f]{32}")
# write_atomic's temporary name: "." + name + "." + the run's token + "." + a count + ".tmp"
_TEMPORARY = re.compile(r"\.(?P<base>.+)\.(?P<token>[0-9a-f]{32})\.[0-9]+\.tmp")

_CLAIMED: dict[str, ResultsFolder] = {}  # absolute folder path -> the run that holds it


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


def _owner(path: Path) -> ResultsFolder | None:
    """The claimed folder (the innermost) that `path` lies in, if any."""
    path = Path(os.path.abspath(path))
    for parent in path.parents:
        owner = _CLAIMED.get(str(parent))
        if owner is not None:
            return owner
    return None


def _new_temporary(path: Path, token: str) -> Path:
    """Create (exclusively, never through a link) the temporary file of a write to `path`."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | \
        getattr(os, "O_CLOEXEC", 0)
    for count in range(1000):
        temporary = path.parent / f".{path.name}.{token}.{count}.tmp"
        try:
            os.close(os.open(temporary, flags, 0o644))
            return temporary
        except FileExistsError:
            continue
    raise OSError(f"no free temporary name beside {path}")


def _replace(path: Path, writer: Callable[[Path], object], token: str,
             before_rename: Callable[[Path], None] | None = None) -> None:
    """Write through a temporary file (named with `token`) beside `path`, fsync it, call
    `before_rename(temporary)`, rename it over `path`; the temporary never outlives it."""
    temporary = _new_temporary(path, token)
    try:
        writer(temporary)
        os.chmod(temporary, 0o644)  # results are meant to be shared
        _fsync(temporary)
        if before_rename is not None:
            before_rename(temporary)
        os.replace(temporary, path)
        _fsync(path.parent, directory=True)
    finally:
        if kind(temporary) != "missing":
            temporary.unlink()


def write_atomic(path: Path, writer: Callable[[Path], object]) -> None:
    """Write through a temporary file in the same folder, fsync it, rename over `path`.
    Inside a claimed results folder the temporary carries the run's token and the file's
    sha256 is recorded in the manifest before the rename."""
    path = Path(path)
    owner = _owner(path)
    if owner is None:
        path.parent.mkdir(parents=True, exist_ok=True)
        _replace(path, writer, secrets.token_hex(16))
        return
    owner.check(path)
    make_folders(owner.folder, path.parent)
    _replace(path, writer, owner.token,
             lambda temporary: owner.record(path, file_digest(temporary)))


def write_text(path: Path, text: str) -> None:
    write_atomic(path, lambda p: p.write_text(text, encoding="utf-8"))


def read_key(folder: Path) -> str | None:
    """The key in a folder's run.yaml, when it is one cdoc could have written."""
    try:
        raw = read_regular(Path(folder) / RUN_FILE, MAX_RUN_FILE_BYTES, root=Path(folder))
        # cdoc's own file, read with libyaml where PyYAML has it (4x faster)
        loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
        data = yaml.load(raw.decode("utf-8"), Loader=loader)  # noqa: S506
    except (OSError, UnsafePath, yaml.YAMLError, ValueError, RecursionError):
        return None
    key = data.get("key") if isinstance(data, dict) else None
    return key if isinstance(key, str) and _KEY.fullmatch(key) else None


def _shown(names: list[str]) -> str:
    return ", ".join(names[:3]) + (", ..." if len(names) > 3 else "")


def _lock_holder(path: Path) -> str | None:
    """The pid a lock file names ("" for none), or None when it is not one cdoc wrote."""
    try:
        text = read_regular(path, 64).decode("ascii").strip()
    except (UnsafePath, OSError, UnicodeDecodeError):
        return None
    return text if text == "" or text.isdigit() else None


class ForeignManifest(Exception):
    """A manifest that does not prove cdoc wrote it."""


@dataclass
class Manifest:
    """What cdoc wrote in a folder: each file (relative path) with the sha256 digests its
    content may have (the newest first; the one before it while a replace is in flight),
    and the tokens of runs whose temporary files may still be there."""

    files: dict[str, list[str]] = field(default_factory=dict)
    tokens: list[str] = field(default_factory=list)

    def encode(self) -> str:
        record = {"written_by": "cdoc", "format": MANIFEST_FORMAT,
                  "files": dict(sorted(self.files.items())), "tokens": self.tokens}
        record["checksum"] = _checksum(record)
        return json.dumps(record, indent=1) + "\n"

    @staticmethod
    def decode(raw: bytes) -> Manifest:
        try:
            record = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError):
            raise ForeignManifest("it is not JSON") from None
        if not isinstance(record, dict) or record.get("written_by") != "cdoc":
            raise ForeignManifest("it is not a cdoc manifest")
        if record.get("format") != MANIFEST_FORMAT:
            raise ForeignManifest("it is of another format (cdoc before 0.5 wrote it)")
        checksum = record.pop("checksum", None)
        if checksum != _checksum(record):
            raise ForeignManifest("its checksum does not match: it was edited or damaged")
        files, tokens = record.get("files"), record.get("tokens")
        if not isinstance(files, dict) or not isinstance(tokens, list) or \
                not all(isinstance(d, list) and all(isinstance(x, str) for x in d)
                        for d in files.values()) or \
                not all(isinstance(t, str) and _TOKEN.fullmatch(t) for t in tokens):
            raise ForeignManifest("its entries are not what cdoc writes")
        return Manifest({str(name): list(d) for name, d in files.items()}, list(tokens))


def _checksum(record: dict) -> str:
    text = json.dumps(record, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def read_manifest(folder: Path) -> Manifest | None:
    """The manifest of `folder`, None where there is none; ForeignManifest where one is
    there but does not verify (or is not a regular file)."""
    path = Path(folder) / MANIFEST
    if kind(path) == "missing":
        return None
    try:
        return Manifest.decode(read_regular(path, MAX_MANIFEST_BYTES, root=Path(folder)))
    except (UnsafePath, OSError) as error:
        raise ForeignManifest(str(error)) from None


def is_cdoc_folder(path: Path) -> bool:
    return kind(path) == "folder" and kind(Path(path) / MANIFEST) == "file"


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
        self.manifest = Manifest()
        self.token = secrets.token_hex(16)
        self._lock: int | None = None

    def _refuse(self, message: str) -> InputError:
        return InputError("command line", "--out", f"{self.folder}{message}")

    def _refuse_link(self, error: UnsafePath) -> InputError:
        return self._refuse(f": {error}; cdoc reads and writes nothing through links")

    def _in_use(self) -> InputError:
        holder = _lock_holder(self.folder / LOCK) or "unknown"
        return self._refuse(f" is in use by another cdoc run (pid {holder}); wait for it to "
                            "finish or choose another folder")

    # -- claiming ---------------------------------------------------------------------

    def claim(self) -> ResultsFolder:
        """Make the folder ours: refuse links and other files, lock, archive another run's
        outputs, remove a killed run's temporary files."""
        folder = self.folder
        if str(folder).strip() == "":
            raise InputError("command line", "--out", "an empty path is not a folder")
        if os.path.islink(folder) and not os.path.exists(folder):
            raise self._refuse(" is a symbolic link that leads to no folder (a loop, or a "
                               "missing target)")
        if folder.exists() and not folder.is_dir():
            raise self._refuse(" exists and is not a folder")
        self._refuse_links()
        self._refuse_if_busy()  # before judging files another run may be writing
        manifest = self._verified_manifest()
        previous_tokens = list(manifest.tokens) if manifest else []
        self.manifest = self._owned_part(manifest)  # refuses other files (unless allowed)
        try:
            parent = _owner(folder)
            if parent is not None:
                make_folders(parent.folder, folder)
            else:
                folder.mkdir(parents=True, exist_ok=True)
            self._acquire_lock()
            _CLAIMED[os.path.abspath(folder)] = self
            self.manifest.tokens = previous_tokens + [self.token]
            self._save_manifest()
            previous = read_key(folder)
            outputs = sorted(name for name in self.manifest.files
                             if "/" not in name and kind(folder / name) == "file")
            if outputs and previous != self.key:
                self.archived_to = self._archive(outputs, previous or "unknown")
            self._remove_leftovers(previous_tokens)
            self.manifest.tokens = [self.token]
            self._save_manifest()
            if self.solution_key is not None:
                make_folders(folder, folder / CACHE / self.solution_key)
        except UnsafePath as error:
            self.release()
            raise self._refuse_link(error) from None
        except OSError as error:
            self.release()
            raise self._refuse(f": {error.strerror or error}") from None
        return self

    def _refuse_links(self) -> None:
        """No link below the folder that holds this one, and none of cdoc's names a link."""
        parent = _owner(self.folder)
        try:
            if parent is not None:
                check_inside(parent.folder, self.folder)
            for name in (MANIFEST, LOCK, CACHE, ARCHIVE, RUN_FILE):
                if kind(self.folder / name) == "link":
                    raise UnsafePath(f"{self.folder / name} is a symbolic link")
        except UnsafePath as error:
            raise self._refuse_link(error) from None

    def _verified_manifest(self) -> Manifest | None:
        if not self.folder.is_dir():
            return None
        try:
            return read_manifest(self.folder)
        except ForeignManifest as why:
            raise self._refuse(f" has a {MANIFEST} that does not verify ({why}); cdoc "
                               "moves, replaces and deletes nothing in a folder it cannot "
                               "prove it wrote: choose a new --out") from None

    def _owned_part(self, manifest: Manifest | None) -> Manifest:
        """The part of the manifest that is still cdoc's (top-level files whose content is
        what cdoc wrote; archive and cache entries by name); refuses a folder holding
        anything else unless other files are allowed, and then leaves them alone."""
        folder = self.folder
        owned = Manifest(dict(manifest.files), list(manifest.tokens)) if manifest else \
            Manifest()
        if not folder.is_dir():
            return owned
        strangers, changed = [], []
        for entry in sorted(folder.iterdir()):
            name, what = entry.name, kind(entry)
            if name == MANIFEST or name in HARMLESS or self._is_leftover(name, owned):
                continue
            if name == LOCK:
                if what == "file" and _lock_holder(entry) is not None:
                    continue
            elif name in owned.files:
                if what == "file" and file_digest(entry) in owned.files[name]:
                    continue
                del owned.files[name]  # changed since cdoc wrote it: the user's now
                changed.append(name)
                continue
            elif what == "folder" and (is_cdoc_folder(entry) or
                                       (name in (CACHE, ARCHIVE) and
                                        self._all_ours(entry, owned))):
                continue
            strangers.append(f"{name} (a symbolic link)" if what == "link" else name)
        if (strangers or changed) and not self.allow_other_files:
            parts = [f"{len(found)} file(s) {what} ({_shown(found)})" for found, what in
                     ((strangers, "cdoc did not write"),
                      (changed, "changed since cdoc wrote them")) if found]
            raise self._refuse(f" holds {' and '.join(parts)}; choose an empty or new "
                               "folder, or pass --allow-other-files to write beside them "
                               "(cdoc never moves, replaces or deletes them)")
        clashes = [name for name in [*strangers, *changed]
                   if name.removesuffix(" (a symbolic link)") in OUTPUT_NAMES]
        if clashes:
            raise self._refuse(f" holds {_shown(clashes)}, named like cdoc's own outputs but "
                               "not as cdoc wrote them (a first-release folder, or edited "
                               "by hand); cdoc does not replace them: move them away or "
                               "choose a new --out")
        return owned

    def _all_ours(self, directory: Path, owned: Manifest) -> bool:
        try:
            files, others = walk_files(directory)
        except (UnsafePath, OSError):
            return False
        names = [str(p.relative_to(self.folder)) for p in files]
        # a cache entry that is not a regular file any more is damage, solved again
        odd = [str(p.relative_to(self.folder)) for p in others]
        return all(n in owned.files or self._is_leftover(n, owned) for n in names) and \
            all(n in owned.files and n.startswith(f"{CACHE}/") for n in odd)

    def _is_leftover(self, name: str, manifest: Manifest) -> bool:
        """Whether `name` is the temporary file of a write by a run recorded in `manifest`
        (or the manifest that run was writing when it ended, which records its token)."""
        match = _TEMPORARY.fullmatch(Path(name).name)
        if match is None:
            return False
        if match["token"] in manifest.tokens:
            return True
        if match["base"] != MANIFEST or "/" in name:
            return False
        try:
            written = Manifest.decode(read_regular(self.folder / name, MAX_MANIFEST_BYTES,
                                                   root=self.folder))
        except (ForeignManifest, UnsafePath, OSError):
            return False
        return match["token"] in written.tokens

    def _remove_leftovers(self, tokens: list[str]) -> None:
        """The temporary files that the killed runs of `tokens` left (ours by token)."""
        recorded = Manifest(self.manifest.files, tokens)
        candidates = [p for p in self.folder.iterdir() if kind(p) == "file"]
        if kind(self.folder / CACHE) == "folder":
            candidates += walk_files(self.folder / CACHE)[0]
        for path in candidates:
            name = str(path.relative_to(self.folder))
            if name not in self.manifest.files and self._is_leftover(name, recorded):
                path.unlink()

    def _refuse_if_busy(self) -> None:
        """Refuse when another run holds the lock (asked without creating anything)."""
        import fcntl

        path = self.folder / LOCK
        if kind(path) != "file":
            return
        try:
            descriptor = os.open(path, READ_FLAGS)
        except OSError:
            return
        try:
            fcntl.flock(descriptor, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            raise self._in_use() from None
        finally:
            os.close(descriptor)

    def _acquire_lock(self) -> None:
        import fcntl

        path = self.folder / LOCK
        flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | \
            getattr(os, "O_CLOEXEC", 0)
        for _ in range(20):
            descriptor = os.open(path, flags, 0o644)
            if not stat.S_ISREG(os.fstat(descriptor).st_mode):
                os.close(descriptor)
                raise UnsafePath(f"{path} is not a regular file")
            try:
                fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(descriptor)
                raise self._in_use() from None
            try:  # the holder removes the file as it ends: is ours still the one there?
                same = os.lstat(path).st_ino == os.fstat(descriptor).st_ino
            except FileNotFoundError:
                same = False
            if not same:
                os.close(descriptor)
                continue
            stale = os.read(descriptor, 32).decode(errors="replace").strip()
            if stale:
                self.note(f"{self.folder}: took over the lock of an earlier cdoc run (pid "
                          f"{stale}) that ended without releasing it")
            os.lseek(descriptor, 0, os.SEEK_SET)
            os.ftruncate(descriptor, 0)
            os.write(descriptor, str(os.getpid()).encode())
            self._lock = descriptor
            return
        raise OSError(f"{path} kept changing; try again")

    def release(self) -> None:
        """Let the next run have the folder: no token left to clean up, the lock removed
        (also when the process ends, which drops the lock)."""
        if self._lock is None:
            return
        _CLAIMED.pop(os.path.abspath(self.folder), None)
        try:
            if self.token in self.manifest.tokens:
                self.manifest.tokens.remove(self.token)
                self._save_manifest()
        except OSError:
            pass  # the token stays recorded: the next run cleans up after this one
        try:
            if os.lstat(self.folder / LOCK).st_ino == os.fstat(self._lock).st_ino:
                os.unlink(self.folder / LOCK)
        except OSError:
            pass
        os.close(self._lock)  # closing the descriptor drops the flock
        self._lock = None

    def __enter__(self) -> ResultsFolder:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def _save_manifest(self) -> None:
        text = self.manifest.encode()
        _replace(self.folder / MANIFEST, lambda p: p.write_text(text, encoding="utf-8"),
                 self.token)

    def _archive(self, names: list[str], previous: str) -> Path:
        """Move the earlier run's files (and only those) to archive/<previous key>/."""
        target = self.folder / ARCHIVE / previous
        suffix = 1
        while kind(target) != "missing":
            suffix += 1
            target = self.folder / ARCHIVE / f"{previous}-{suffix}"
        relative = target.relative_to(self.folder)
        for name in names:  # the new places are ours before anything moves
            self.manifest.files[f"{relative}/{name}"] = list(self.manifest.files[name])
        self._save_manifest()
        make_folders(self.folder, target)
        for name in names:
            os.rename(self.folder / name, target / name)
            del self.manifest.files[name]
        self._save_manifest()
        return target

    # -- writing ----------------------------------------------------------------------

    def check(self, path: Path) -> None:
        """Refuse a write to `path` through a link, or over a file cdoc did not write."""
        try:
            check_inside(self.folder, path)
        except UnsafePath as error:
            raise self._refuse_link(error) from None
        name = str(Path(path).relative_to(self.folder))
        if name not in self.manifest.files and kind(path) != "missing":
            raise self._refuse(f": {name} is not a file cdoc wrote (or it changed since); "
                               "cdoc does not replace it: move it away or choose a new "
                               "--out")

    def record(self, path: Path, digest: str | None) -> None:
        """Note that cdoc is about to put content of `digest` at `path` (before it does)."""
        name = str(Path(path).relative_to(self.folder))
        earlier = self.manifest.files.get(name, [])
        self.manifest.files[name] = [d for d in [digest, *earlier[:1]] if d]
        self._save_manifest()

    def path(self, name: str) -> Path:
        """Where the file `name` goes (checked: no link, not a file of someone else's);
        write_atomic records it as cdoc's before it appears."""
        target = self.folder / name
        self.check(target)
        return target

    # -- cache of solutions -----------------------------------------------------------

    def _solution_name(self, alpha: float) -> str:
        return f"{CACHE}/{self.solution_key}/alpha_{float(alpha)!r}.npz"

    def load_solution(self, alpha: float, layout_on: Callable[[Mesh], Layout]
                      ) -> Solution | None:
        """The cached solution of `alpha`, its values laid out on its mesh by `layout_on`
        (its scheme's), or None: none cached, --force, or damaged (then with a note; the
        caller recomputes it)."""
        path = self.folder / self._solution_name(alpha)
        if self.force or kind(path) == "missing":
            return None
        try:
            raw = read_regular(path, MAX_CACHE_BYTES, root=self.folder)
            header, _, payload = raw.partition(b"\n")
            if not header.startswith(CACHE_MAGIC) or \
                    header[len(CACHE_MAGIC):].decode() != hashlib.sha256(payload).hexdigest():
                raise ValueError("checksum does not match")
            with np.load(io.BytesIO(payload), allow_pickle=False) as data:
                if float(data["alpha"]) != float(alpha) or \
                        not _STATUS.fullmatch(str(data["status"])):
                    raise ValueError("its alpha or status is not one cdoc writes")
                mesh = Mesh(data["breakpoints"], data["degrees"],
                            data["free"] if "free" in data.files else ())
                return Solution(
                    alpha=float(data["alpha"]), status=str(data["status"]),
                    layout=layout_on(mesh),
                    Z=data["Z"], U=data["U"], J=float(data["J"]), J_s=float(data["J_s"]),
                    sensitivity=float(data["sensitivity"]),
                    iterations=int(data["iterations"]), solve_s=float(data["solve_s"]),
                    n=int(data["n"]), mu0=data["mu0"],
                    mu0_error=data["mu0_error"] if "mu0_error" in data.files else np.zeros(0),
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
        """Cache `solution` (checksummed); where its entry's name is taken by something
        that is not a file (a folder), it is not cached, with a note."""
        target = self.folder / self._solution_name(solution.alpha)
        if kind(target) not in ("missing", "file"):
            self.note(f"{target} is not a file; the solution of alpha={solution.alpha:g} "
                      "is not cached")
            return
        buffer = io.BytesIO()
        arrays: dict[str, Any] = {
            f"warm_{key}": np.asarray(solution.warm.get(key, np.zeros(0)), dtype=float).ravel()
            for key in ("x", "lam_x", "lam_g")}
        np.savez(buffer, alpha=solution.alpha, status=solution.status, Z=solution.Z,
                 U=solution.U, breakpoints=solution.mesh.boundaries,
                 degrees=solution.mesh.degrees,
                 free=np.asarray(solution.mesh.free, dtype=int), n=solution.n,
                 mu0=solution.mu0, mu0_error=solution.mu0_error,
                 error_estimate=solution.error_estimate,
                 J=solution.J, J_s=solution.J_s,
                 sensitivity=solution.sensitivity, iterations=solution.iterations,
                 solve_s=solution.solve_s, return_status=solution.return_status,
                 message=solution.message, **arrays)
        payload = buffer.getvalue()
        header = CACHE_MAGIC + hashlib.sha256(payload).hexdigest().encode() + b"\n"
        write_atomic(self.path(self._solution_name(solution.alpha)),
                     lambda p: p.write_bytes(header + payload))

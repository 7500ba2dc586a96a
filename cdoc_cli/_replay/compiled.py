"""CasADi functions compiled to C with the system's compiler, cached by a hash of their
source (`solver.compile`, docs/problem-format.md).

The C code is CasADi's own code generation of a function cdoc built from the problem
file's expressions (which passed the grammar of `expr`). The library goes to a per-user
cache outside every results folder (`cache_folder`: $CDOC_CACHE_DIR, else
$XDG_CACHE_HOME/cdoc/compiled, else ~/.cache/cdoc/compiled), a folder that must be the
user's own and writable by nobody else; beside each `<hash>.so` cdoc writes
`<hash>.so.sha256`, the sha256 of the library it built. A library is loaded only when it is
a regular file (no link) whose bytes match that record, and it is loaded from a private
copy of the verified bytes, so nothing can swap it between the check and the load; a
library that does not verify is built again. The cache is kept under MAX_CACHE_BYTES of
libraries: after each build the least recently used ones go (a load counts as a use), and
so do the partial files of builds that died. The compiler runs in its own process group
under COMPILE_TIMEOUT. A missing compiler, a failed or hung compile or an unsafe cache
gives None, and the caller goes on with the interpreted function (with a note).
"""

from __future__ import annotations

import atexit
import hashlib
import os
import re
import shutil
import signal
import stat
import subprocess
import tempfile
import time
from pathlib import Path

import casadi as cs

from .._outputs.safefs import UnsafePath, read_regular

FLAGS = ("-O1", "-fPIC", "-shared")  # -O1: most of -O3's speed at a third of its time
COMPILE_TIMEOUT = 120.0  # seconds; beyond it the compiler is killed, the replay interpreted
MAX_LIBRARY_BYTES = 256_000_000
# `auto` compiles a replay of at least AUTO_WORK draw-points a worker: draws x collocation
# points x substeps. The compile of the per-segment C takes 0.1-0.4 s and saves about
# 0.4-1.2 us a draw-point (Zermelo, the quadrotor), so it pays from about 750,000.
AUTO_WORK = 1_000_000
MAX_CACHE_BYTES = 200_000_000  # the libraries kept in the cache: 400-4000 replays' worth
STALE_PART_SECONDS = 3600.0  # a build's partial file this old belongs to a dead build
AUTO_MAX_SOURCE = 2_000_000  # ...and whose C is at most this many bytes (gcc -O1 takes
# about 3.4 s a megabyte; the replays of problems/ are 30-110 kB)


def cache_folder() -> Path:
    """Where compiled replays are cached for this user (module docstring)."""
    if os.environ.get("CDOC_CACHE_DIR"):
        return Path(os.environ["CDOC_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "cdoc" / "compiled"


def _safe_cache(folder: Path) -> str:
    """"" when `folder` (created 0700 if missing) is a real folder of this user's that
    nobody else may write; else why not."""
    try:
        folder.mkdir(parents=True, exist_ok=True, mode=0o700)
        info = os.lstat(folder)
    except OSError as error:
        return f"the cache folder {folder} cannot be made ({error.strerror or error})"
    if stat.S_ISLNK(info.st_mode) or not stat.S_ISDIR(info.st_mode):
        return f"the cache folder {folder} is a symbolic link or not a folder"
    if hasattr(os, "getuid") and info.st_uid != os.getuid():
        return f"the cache folder {folder} belongs to another user"
    if info.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return f"others may write the cache folder {folder}"
    return ""


_PRIVATE: list[str] = []  # private copies of loaded libraries, removed at exit


def _private_copy(data: bytes) -> Path:
    if not _PRIVATE:
        _PRIVATE.append(tempfile.mkdtemp(prefix="cdoc-libraries-"))
        atexit.register(shutil.rmtree, _PRIVATE[0], True)
    handle, name = tempfile.mkstemp(dir=_PRIVATE[0], suffix=".so")
    with os.fdopen(handle, "wb") as out:
        out.write(data)
    return Path(name)


def _verified(library: Path) -> bytes | None:
    """The library's bytes when they match the sha256 cdoc recorded as it built it."""
    try:
        data = read_regular(library, MAX_LIBRARY_BYTES)
        record = read_regular(Path(f"{library}.sha256"), 200).decode("ascii").strip()
    except (UnsafePath, OSError, UnicodeDecodeError):
        return None
    return data if hashlib.sha256(data).hexdigest() == record else None


_LIBRARY = re.compile(r"[0-9a-f]{24}\.so")
_PART = re.compile(r"\.[0-9a-f]{24}\.so\.[0-9a-f.]+?(\.sha256)?\.part")


def _build(cc: str, source: Path, library: Path, work: Path) -> str:
    """Compile `source` into `library` with its sha256 beside it; "" or why it failed."""
    partial = library.parent / f".{library.name}.{os.getpid()}.{os.urandom(4).hex()}.part"
    record = library.parent / f".{library.name}.{os.urandom(8).hex()}.sha256.part"
    log = work / "compiler.log"
    try:
        with open(log, "wb") as output:
            process = subprocess.Popen([cc, *FLAGS, str(source), "-o", str(partial), "-lm"],
                                       stdin=subprocess.DEVNULL, stdout=output,
                                       stderr=subprocess.STDOUT, start_new_session=True)
            try:
                code = process.wait(timeout=COMPILE_TIMEOUT)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)  # the compiler and all it started
                process.wait()
                return f"the C compiler did not finish within {COMPILE_TIMEOUT:g} s"
        if code != 0:
            text = log.read_text(errors="replace").strip().splitlines()[:1]
            return f"the C compiler failed ({text[0] if text else f'exit code {code}'})"
        data = read_regular(partial, MAX_LIBRARY_BYTES)
        record.write_text(hashlib.sha256(data).hexdigest() + "\n", encoding="ascii")
        os.replace(partial, library)  # atomic: a parallel compile writes the same
        os.replace(record, Path(f"{library}.sha256"))
        return ""
    except (OSError, UnsafePath, subprocess.SubprocessError) as error:
        return f"the C compiler could not run ({error})"
    finally:  # neither temporary outlives the build, whatever happened
        partial.unlink(missing_ok=True)
        record.unlink(missing_ok=True)


def _used(library: Path) -> None:
    """Mark a cached library as just used (its mtime), which `_prune` goes by."""
    try:
        os.utime(library, follow_symlinks=False)
    except OSError:
        pass  # a library in use is kept longer; nothing is lost when it is not


def _prune(folder: Path, keep: Path, limit: int) -> None:
    """Remove the least recently used libraries (with their records) until those left
    total at most `limit` bytes, and the partial files of builds older than
    STALE_PART_SECONDS. Only cdoc's own names, regular files, never `keep`; best effort
    (a library removed under a parallel run is read already or built again)."""
    libraries, now = [], time.time()
    try:
        with os.scandir(folder) as entries:
            for entry in entries:
                if not entry.is_file(follow_symlinks=False):
                    continue
                info = entry.stat(follow_symlinks=False)
                if _LIBRARY.fullmatch(entry.name) and entry.name != keep.name:
                    libraries.append((info.st_mtime, info.st_size, entry.name))
                elif _PART.fullmatch(entry.name) and now - info.st_mtime > STALE_PART_SECONDS:
                    (folder / entry.name).unlink(missing_ok=True)
        total = sum(size for _, size, _ in libraries) + keep.stat().st_size
        for _, size, name in sorted(libraries):
            if total <= limit:
                break
            (folder / f"{name}.sha256").unlink(missing_ok=True)
            (folder / name).unlink(missing_ok=True)
            total -= size
    except OSError:
        pass


def compiler() -> str | None:
    """The C compiler: $CC if set, else cc or gcc on the PATH; None when there is none."""
    candidates = [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc", "clang"]
    for name in candidates:
        found = shutil.which(name)
        if found:
            return found
    return None


def wants_compile(setting: str, work: int) -> bool:
    """Whether a Monte-Carlo replay of `work` draw-points (AUTO_WORK) should be compiled."""
    if setting == "never":
        return False
    return setting == "always" or work >= AUTO_WORK


def compiled(function: cs.Function, folder: str | Path | None = None,
             max_source: int | None = None) -> tuple[cs.Function | None, str]:
    """(the compiled function, "") or (None, why not). The library is cached in `folder`
    (default `cache_folder()`) under the sha256 of its C source, the compiler and the
    flags. A source larger than `max_source` bytes is not compiled (unless its library is
    already cached)."""
    cc = compiler()
    if cc is None:
        return None, "no C compiler found (set CC or install gcc)"
    folder = Path(folder) if folder is not None else cache_folder()
    unsafe = _safe_cache(folder)
    if unsafe:
        return None, unsafe
    with tempfile.TemporaryDirectory() as work:
        name = "cdoc_function"
        generator = cs.CodeGenerator(f"{name}.c")
        generator.add(function)
        generator.generate(work + os.sep)
        source = Path(work) / f"{name}.c"
        digest = hashlib.sha256(source.read_bytes() + cc.encode() +
                                " ".join(FLAGS).encode()).hexdigest()[:24]
        library = folder / f"{digest}.so"
        data = _verified(library)
        size = source.stat().st_size
        if data is None and max_source is not None and size > max_source:
            return None, (f"its C source is {size / 1e6:.1f} MB, more than auto compiles "
                          f"({max_source / 1e6:.0f} MB: about {3.4 * size / 1e6:.0f} s of "
                          "compiling); solver.compile: always compiles it")
        if data is None:
            why = _build(cc, source, library, Path(work))
            if why:
                return None, why
            data = _verified(library)
            if data is None:
                return None, f"the library built in {folder} did not verify"
            _prune(folder, library, MAX_CACHE_BYTES)
        else:
            _used(library)
    copy = _private_copy(data)
    try:
        return cs.external(function.name(), str(copy)), ""
    except RuntimeError as error:
        return None, f"the compiled library did not load ({str(error).splitlines()[0]})"

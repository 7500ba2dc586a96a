"""CasADi functions compiled to C with the system's compiler, cached by a hash of their
source (`solver.compile`, docs/problem-format.md).

The C code is CasADi's own code generation of a function cdoc built from the problem
file's expressions (which passed the grammar of `expr`). The library goes to a per-user
cache outside every results folder (`cache_folder`: $CDOC_CACHE_DIR, else
$XDG_CACHE_HOME/cdoc/compiled, else ~/.cache/cdoc/compiled), a folder that must be the
user's own, writable by it and by nobody else; beside each `<hash>.so` cdoc writes
`<hash>.so.sha256`, the sha256 of the library it built, and it records the name of every
file it writes there (partial files of a build included) in the folder's INDEX before
writing it. A library is loaded only when it and its record are regular files (no link)
of this user's whose bytes match, and it is loaded from a private copy of the verified
bytes, so nothing can swap it between the check and the load; a library that does not
verify is built again. The cache is kept under MAX_CACHE_BYTES of libraries: after each
build the least recently used ones go (a load counts as a use), and so do the partial
files of builds that died; only files named in the index are ever removed, however much
another file's name looks like cdoc's. The compiler runs in its own process group under
COMPILE_TIMEOUT, and once it has hung, this process compiles nothing more. A missing
compiler, a failed or hung compile, or a cache that is unsafe or cannot be written gives
None, and the caller goes on with the interpreted function (with a note).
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

from ..safefs import UnsafePath, read_regular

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
INDEX = "cdoc-compiled-index.txt"  # the names of the files cdoc wrote in the cache folder
INDEX_HEADER = "# cdoc compiled-replay cache: files cdoc wrote here, one name a line\n"
MAX_INDEX_BYTES = 8_000_000  # about 150,000 builds; past it nothing more is cached
_HUNG: list[str] = []  # why the compiler is not run again in this process, once it hung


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
    if not os.access(folder, os.W_OK | os.X_OK):  # also a read-only file system, as root
        return f"the cache folder {folder} cannot be written"
    return ""


def _uid() -> int | None:
    return os.getuid() if hasattr(os, "getuid") else None


def _recorded(folder: Path) -> set[str] | None:
    """The names in the folder's index (an empty set where there is none yet); None when
    the index is not cdoc's (another user's, a link, not begun by INDEX_HEADER)."""
    try:
        text = read_regular(folder / INDEX, MAX_INDEX_BYTES, owner=_uid()).decode("utf-8")
    except FileNotFoundError:
        return set()
    except (UnsafePath, OSError, UnicodeDecodeError):
        return None
    if not text.startswith(INDEX_HEADER):
        return None
    return {line for line in text[len(INDEX_HEADER):].splitlines()
            if _LIBRARY.fullmatch(line) or _PART.fullmatch(line) or
            _LIBRARY.fullmatch(line.removesuffix(".sha256"))}


def _foreign(library: Path) -> bool:
    """Whether the library or its record exists without cdoc's index naming it."""
    ours = _recorded(library.parent) or set()
    return any(os.path.lexists(path) and path.name not in ours
               for path in (library, Path(f"{library}.sha256")))


def _record(folder: Path, *names: str) -> bool:
    """Add `names` to the folder's index (made, with its header, if missing) before the
    files are written; False when the index is not cdoc's, full or cannot be written."""
    index = folder / INDEX
    flags = os.O_WRONLY | os.O_APPEND | getattr(os, "O_NOFOLLOW", 0)
    try:
        try:
            descriptor = os.open(index, flags | os.O_CREAT | os.O_EXCL, 0o600)
            os.write(descriptor, INDEX_HEADER.encode())
        except FileExistsError:
            if _recorded(folder) is None:
                return False
            descriptor = os.open(index, flags)
        try:
            info = os.fstat(descriptor)
            if not stat.S_ISREG(info.st_mode) or info.st_size > MAX_INDEX_BYTES or \
                    (_uid() is not None and info.st_uid != _uid()):
                return False
            os.write(descriptor, "".join(f"{name}\n" for name in names).encode())
        finally:
            os.close(descriptor)
    except OSError:
        return False
    return True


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
    """The library's bytes when they match the sha256 cdoc recorded as it built it, both
    files this user's own."""
    try:
        data = read_regular(library, MAX_LIBRARY_BYTES, owner=_uid())
        record = read_regular(Path(f"{library}.sha256"), 200,
                              owner=_uid()).decode("ascii").strip()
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
    if _HUNG:
        return _HUNG[0]
    if not _record(library.parent, partial.name, record.name, library.name,
                   f"{library.name}.sha256"):
        return f"the cache index {library.parent / INDEX} is not cdoc's or cannot be written"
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
                _HUNG.append(f"the C compiler did not finish within {COMPILE_TIMEOUT:g} s "
                             "(once in this run: nothing more is compiled)")
                return _HUNG[0]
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
        for temporary in (partial, record):
            try:
                temporary.unlink(missing_ok=True)
            except OSError:
                pass  # a folder that became unwritable: the build has failed already


def _used(library: Path) -> None:
    """Mark a cached library as just used (its mtime), which `_prune` goes by."""
    try:
        os.utime(library, follow_symlinks=False)
    except OSError:
        pass  # a library in use is kept longer; nothing is lost when it is not


def _prune(folder: Path, keep: Path, limit: int) -> None:
    """Remove the least recently used libraries (with their records) until those left
    total at most `limit` bytes, and the partial files of builds older than
    STALE_PART_SECONDS. Only names cdoc recorded in its index, regular files of this
    user's, never `keep`; best effort (a library removed under a parallel run is read
    already or built again)."""
    libraries, now = [], time.time()
    ours = _recorded(folder)
    if not ours:
        return
    try:
        with os.scandir(folder) as entries:
            for entry in entries:
                if entry.name not in ours or not entry.is_file(follow_symlinks=False):
                    continue
                info = entry.stat(follow_symlinks=False)
                if _uid() is not None and info.st_uid != _uid():
                    continue
                if _LIBRARY.fullmatch(entry.name) and entry.name != keep.name:
                    libraries.append((info.st_mtime, info.st_size, entry.name))
                elif _PART.fullmatch(entry.name) and now - info.st_mtime > STALE_PART_SECONDS:
                    (folder / entry.name).unlink(missing_ok=True)
        total = sum(size for _, size, _ in libraries) + keep.stat().st_size
        for _, size, name in sorted(libraries):
            if total <= limit:
                break
            if f"{name}.sha256" in ours:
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
    try:
        data, why = _cached_library(function, cc, folder, max_source)
    except OSError as error:  # a folder that cannot be written after all, a full disk
        return None, f"the compiled replay could not be cached in {folder} ({error})"
    if data is None:
        return None, why
    try:
        copy = _private_copy(data)
    except OSError as error:
        return None, f"the compiled library could not be copied to load it ({error})"
    try:
        return cs.external(function.name(), str(copy)), ""
    except RuntimeError as error:
        return None, f"the compiled library did not load ({str(error).splitlines()[0]})"


def _cached_library(function: cs.Function, cc: str, folder: Path,
                    max_source: int | None) -> tuple[bytes | None, str]:
    """(the verified bytes of the function's library, found in the cache or built
    there, "") or (None, why not)."""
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
        if data is None and _foreign(library):
            return None, f"{library} is in the cache folder, but cdoc did not write it"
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
    return data, ""

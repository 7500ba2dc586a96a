"""CasADi functions compiled to C with the system's compiler, cached by a hash of their
source (`solver.compile`, docs/problem-format.md).

The C code is CasADi's own code generation of a function cdoc built from the problem
file's expressions (which passed the grammar of `expr`); the library goes to the results
folder's `.cache/compiled/<hash>.so`, so a second run of the same function loads it
instead of compiling again. A missing compiler or a failed compile gives None, and the
caller goes on with the interpreted function (with a note).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as cs

FLAGS = ("-O1", "-fPIC", "-shared")  # -O1: most of -O3's speed at a third of its time
COMPILE_TIMEOUT = 300.0  # seconds; beyond it the interpreted function is used
# `auto` compiles a replay of at least AUTO_WORK draw-points a worker: draws x collocation
# points x substeps. The compile of the per-segment C takes 0.1-0.4 s and saves about
# 0.4-1.2 us a draw-point (Zermelo, the quadrotor), so it pays from about 750,000.
AUTO_WORK = 1_000_000
AUTO_MAX_SOURCE = 2_000_000  # ...and whose C is at most this many bytes (gcc -O1 takes
# about 3.4 s a megabyte; the replays of problems/ are 30-110 kB)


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


def compiled(function: cs.Function, folder: str | Path, max_source: int | None = None
             ) -> tuple[cs.Function | None, str]:
    """(the compiled function, "") or (None, why not). The library is cached in `folder`
    under the sha256 of its C source, the compiler and the flags. A source larger than
    `max_source` bytes is not compiled (unless its library is already cached)."""
    cc = compiler()
    if cc is None:
        return None, "no C compiler found (set CC or install gcc)"
    folder = Path(folder)
    with tempfile.TemporaryDirectory() as work:
        name = "cdoc_function"
        generator = cs.CodeGenerator(f"{name}.c")
        generator.add(function)
        generator.generate(work + os.sep)
        source = Path(work) / f"{name}.c"
        digest = hashlib.sha256(source.read_bytes() + cc.encode() +
                                " ".join(FLAGS).encode()).hexdigest()[:24]
        library = folder / f"{digest}.so"
        size = source.stat().st_size
        if not library.is_file() and max_source is not None and size > max_source:
            return None, (f"its C source is {size / 1e6:.1f} MB, more than auto compiles "
                          f"({max_source / 1e6:.0f} MB: about {3.4 * size / 1e6:.0f} s of "
                          "compiling); solver.compile: always compiles it")
        if not library.is_file():
            folder.mkdir(parents=True, exist_ok=True)
            partial = folder / f".{digest}.{os.getpid()}.so.part"
            try:
                subprocess.run([cc, *FLAGS, str(source), "-o", str(partial), "-lm"],
                               check=True, capture_output=True, timeout=COMPILE_TIMEOUT)
                os.replace(partial, library)  # atomic: a parallel compile writes the same
            except (OSError, subprocess.SubprocessError) as error:
                partial.unlink(missing_ok=True)
                detail = getattr(error, "stderr", b"") or b""
                text = detail.decode(errors="replace").strip().splitlines()[:1]
                return None, f"the C compiler failed ({text[0] if text else error})"
    try:
        return cs.external(function.name(), str(library)), ""
    except RuntimeError as error:
        return None, f"the compiled library did not load ({str(error).splitlines()[0]})"

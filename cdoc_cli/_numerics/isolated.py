"""Work that the alpha's deadline can end even inside C: a forked copy of this process.

IPOPT asks the deadline between iterations (nlp_policy's iteration callback), but one
iteration can last minutes: on a bang-bang control whose switch sits on a breakpoint,
a tightening on 2,275 points spent over 5 minutes in MUMPS, reallocating its memory
over and over inside one factorization (a budget of 10 s, issue 32). A fork costs a few
milliseconds and computes exactly what this process would, so a large NLP is solved in
one, and the child is killed when the deadline passes.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import warnings
from collections.abc import Callable
from typing import Any

GRACE_SECONDS = 1.0  # past the deadline: the child's own callback usually stops it first


def available() -> bool:
    return hasattr(os, "fork")


def run_isolated(work: Callable[[], Any], seconds: float) -> tuple[bool, Any]:
    """(True, work()) computed in a forked child, or (False, None) when it did not finish
    within `seconds` (+ GRACE_SECONDS) and was killed. KeyboardInterrupt in the child (a
    Ctrl-C reaches the whole process group) is raised here; another exception there
    raises RuntimeError here."""
    read, write = multiprocessing.Pipe(duplex=False)
    with warnings.catch_warnings():  # Python 3.12+: forking a threaded process warns
        warnings.simplefilter("ignore", DeprecationWarning)
        pid = os.fork()
    if pid == 0:  # the child: do the work, send it, leave without any clean-up of ours
        code = 0
        try:
            read.close()
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            try:
                result: tuple[str, Any] = ("done", work())
            except KeyboardInterrupt:
                result = ("interrupted", None)
            except BaseException as error:  # reported to the parent
                result = ("error", f"{type(error).__name__}: {error}")
            write.send(result)
        except BaseException:  # the parent sees the missing answer
            code = 1
        finally:
            os._exit(code)
    write.close()
    try:
        if not read.poll(seconds + GRACE_SECONDS):
            return False, None
        try:
            kind, value = read.recv()
        except EOFError:
            raise RuntimeError("the solver's process ended without an answer") from None
    finally:
        read.close()
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        os.waitpid(pid, 0)
    if kind == "interrupted":
        raise KeyboardInterrupt
    if kind == "error":
        raise RuntimeError(value)
    return True, value

"""Every process cdoc starts ends with it.

Figure workers and Monte-Carlo workers watch the cdoc process that started them and exit
within half a second of its end, however it ended (SIGKILL included); the command line
turns SIGTERM into the same orderly stop as Ctrl-C (`Terminated`), so what was solved is
kept, the results folder's lock is released and the workers are stopped on the way out.
"""

from __future__ import annotations

import os
import signal
import threading
import time

_watched: set[int] = set()
WATCH_SECONDS = 0.5


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread like Ctrl-C's KeyboardInterrupt."""


_terminated: list[bool] = []  # set once SIGTERM arrived


def terminated() -> bool:
    """Whether SIGTERM has arrived (a KeyboardInterrupt may have been raised anew since)."""
    return bool(_terminated)


_finishing: list[bool] = []  # set once the command has returned: nothing left to keep


def stop_on_sigterm() -> None:
    """From now on SIGTERM raises Terminated in the main thread (the command line's);
    once `finishing` has been called, it ends the process at once (exit 143) instead: a
    SIGTERM during the interpreter's shutdown has nothing left to stop in order."""
    _finishing.clear()  # a new command (the API's callers may run several)
    _terminated.clear()

    def handler(signum, frame):
        if _finishing:
            os._exit(143)  # the workers watch this process and end within half a second
        _terminated.append(True)
        raise Terminated()

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, handler)


def finishing() -> None:
    """The command has returned (or is leaving with its exit code)."""
    _finishing.append(True)


def end_with_parent(parent: int) -> None:
    """In a worker process: exit as soon as the cdoc process `parent` is gone (killed with
    SIGKILL it cannot stop its workers itself); once per process."""
    if parent in _watched or os.getpid() == parent:
        return
    _watched.add(parent)

    def watch():
        while True:
            try:
                os.kill(parent, 0)
            except ProcessLookupError:
                os._exit(1)
            except PermissionError:
                pass
            if os.getppid() == 1:
                os._exit(1)
            time.sleep(WATCH_SECONDS)

    threading.Thread(target=watch, name="cdoc-parent-watch", daemon=True).start()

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


def stop_on_sigterm() -> None:
    """From now on SIGTERM raises Terminated in the main thread (the command line's)."""
    def handler(signum, frame):
        _terminated.append(True)
        raise Terminated()

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, handler)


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

"""Figures drawn in worker processes while the study goes on.

Matplotlib's drawing, not the numbers, was most of a paper study's time (56-59 % of
`cdoc batch configs/paper.yaml`, issue 25). `Figures.draw` hands a figure set (a `plots`
function and its picklable data) to a pool of worker processes and returns at once;
`wait` writes the PNGs the workers drew, here, through `write_atomic` (so the claimed
folder's manifest records them; a worker never writes into a results folder), and returns
their paths. Without workers (one core, a daemon process, a pool that broke) a set is
drawn here instead: the same bytes either way.
"""

from __future__ import annotations

import atexit
import multiprocessing
import os
import signal
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path

WORKERS = 2  # figure processes at most, and never more than the cores
NICENESS = 10  # how much lower the figure workers' priority is than the study's

_pool: ProcessPoolExecutor | None = None  # one per process, started when first needed


@dataclass(frozen=True)
class Under:
    """`where(name)` of the plot functions for a folder: a picklable folder / name."""

    folder: Path

    def __call__(self, name: str) -> Path:
        return self.folder / name


def _start_worker(parent: int) -> None:
    from ..lifetime import end_with_parent

    end_with_parent(parent)  # a worker never outlives the study's process
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the study's process's
    try:  # the study's own work comes first: figures take the cycles it leaves
        os.nice(NICENESS)
    except OSError:
        pass
    from . import plots  # noqa: F401 - matplotlib imported before the first figure


def _ready() -> None:
    """A task that makes a worker start (and import matplotlib) before it is needed."""


def _render(draw: Callable, args: tuple) -> tuple[object, dict[Path, bytes]]:
    from .plots import rendered

    return rendered(draw, *args)


def _worker_pool() -> ProcessPoolExecutor | None:
    global _pool
    if _pool is None:
        workers = min(WORKERS, os.cpu_count() or 1)
        if workers < 2 or multiprocessing.current_process().daemon:
            return None
        _pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                                    initializer=_start_worker, initargs=(os.getpid(),))
        for _ in range(workers):
            _pool.submit(_ready)
        atexit.register(_drop_pool)
    return _pool


def _drop_pool() -> None:
    """Stop the workers: those still drawing are terminated, not waited for."""
    global _pool
    if _pool is not None:
        workers = list((getattr(_pool, "_processes", None) or {}).values())
        _pool.shutdown(wait=False, cancel_futures=True)
        for process in workers:
            if process.is_alive():
                process.terminate()
    _pool = None


class Figures:
    """The figure sets of one study in flight: `draw` them, then `wait` for their files."""

    def __init__(self, parallel: bool = True):
        self._pool = _worker_pool() if parallel else None
        self._pending: list[tuple[Future | None, Callable, tuple]] = []
        self._written: list[Path] = []

    def draw(self, draw: Callable, *args) -> None:
        """Draw the set `draw(*args)` (a `plots` function, its `where` an `Under`) in a
        worker, or here and now without one."""
        if self._pool is None:
            returned = draw(*args)
            self._written += returned if isinstance(returned, list) else [returned]
            return
        self._pending.append((self._pool.submit(_render, draw, args), draw, args))

    def wait(self) -> list[Path]:
        """Write every set drawn so far; their paths, in the order they were drawn. A
        drawing that failed raises here, as it would have in this process."""
        for future, draw, args in self._pending:
            try:
                _, images = future.result() if future is not None else _render(draw, args)
            except BrokenProcessPool:  # a worker died (killed, out of memory): draw here
                _drop_pool()
                _, images = _render(draw, args)
            for path, data in images.items():
                write_png(path, data)
                self._written.append(path)
        self._pending = []
        written, self._written = self._written, []
        return written


def write_png(path: Path, data: bytes) -> None:
    from .store import write_atomic

    write_atomic(path, lambda p: p.write_bytes(data))

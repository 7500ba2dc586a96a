"""How a long run reports: progress of counted work, and notes. The command line gives a
rich one (bars on stderr); the default one is silent."""

from __future__ import annotations

from contextlib import contextmanager


class Reporter:
    """Receives progress and notes; this one is silent. A subclass (or any object with
    these two methods) shows them."""

    @contextmanager
    def progress(self, description: str, total: int):
        """A context for `total` units of work; it yields `advance(units=1)`."""
        yield lambda advance=1: None

    def note(self, message: str) -> None:
        """One line worth telling the user (a reused cache, a fallback)."""

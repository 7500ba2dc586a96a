"""The transcription schemes: a registry that needs no CasADi (the schema reads it, as it
reads the desensitization methods of formulations/).

A `Scheme` names its transcription class (a `_numerics.transcription.Transcription`) by
module and class, imported when first solved with, or gives a callable that returns it;
`title` is what `cdoc show` and run.yaml say ran. A new scheme is one module (its class)
and one `register(Scheme(...))`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from .registry import add, imported


@dataclass(frozen=True)
class Scheme:
    """One transcription scheme, as the rest of cdoc sees it."""

    name: str  # transcription.method
    title: str  # what ran, in words
    source: str | Callable[[], Any]  # "package.module:Class", or a callable returning it

    def load(self) -> Any:
        """The scheme's Transcription class."""
        return self.source() if callable(self.source) else imported(self.source)


SCHEMES: dict[str, Scheme] = {scheme.name: scheme for scheme in (
    Scheme("radau", "hp Legendre-Gauss-Radau collocation",
           "cdoc_cli._numerics.radau:RadauTranscription"),
)}


def register(scheme: Scheme) -> Scheme:
    """Add a scheme to the registry (a file already validated keeps its scheme)."""
    return add(SCHEMES, scheme.name, scheme, "scheme")

"""The transcription schemes: a registry that needs no CasADi (the schema reads it, as it
reads the desensitization methods of formulations/).

A `Scheme` names its transcription class (a `_numerics.transcription.Transcription`) by
module and class, imported when first solved with, or gives a callable that returns it;
`title` is what `cdoc show` and run.yaml say ran. A new scheme is one module (its class)
and one `register(Scheme(...))`.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Scheme:
    """One transcription scheme, as the rest of cdoc sees it."""

    name: str  # transcription.method
    title: str  # what ran, in words
    source: str | Callable[[], Any]  # "package.module:Class", or a callable returning it

    def load(self) -> Any:
        """The scheme's Transcription class."""
        if callable(self.source):
            return self.source()
        module, _, name = self.source.partition(":")
        return getattr(importlib.import_module(module), name)


SCHEMES: dict[str, Scheme] = {scheme.name: scheme for scheme in (
    Scheme("radau", "hp Legendre-Gauss-Radau collocation",
           "cdoc_cli._numerics.radau:RadauTranscription"),
)}


def register(scheme: Scheme) -> Scheme:
    """Add a scheme to the registry (a file already validated keeps its scheme)."""
    if scheme.name in SCHEMES:
        raise ValueError(f"a scheme named {scheme.name!r} is already registered")
    SCHEMES[scheme.name] = scheme
    return scheme

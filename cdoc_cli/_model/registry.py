"""What the registries of methods, schemes and laws share (formulations/, schemes.py,
laws.py): an entry added once by name, and a named object imported when first used, so
that the schema reads a registry without importing CasADi."""

from __future__ import annotations

import importlib
from typing import Any, TypeVar

Entry = TypeVar("Entry")


def add(registry: dict[str, Entry], name: str, entry: Entry, kind: str) -> Entry:
    """Add `entry` under `name` (a file already validated keeps its entry)."""
    if name in registry:
        raise ValueError(f"a {kind} named {name!r} is already registered")
    registry[name] = entry
    return entry


def imported(source: str) -> Any:
    """The object a "package.module:name" source names, imported now."""
    module, _, name = source.partition(":")
    return getattr(importlib.import_module(module), name)


def known(registry: dict, name: str) -> str:
    """`name` if the registry has it; otherwise the ValueError the schema reports."""
    if name not in registry:
        names = [repr(entry) for entry in registry]
        listed = names[0] if len(names) == 1 else f"{', '.join(names[:-1])} or {names[-1]}"
        raise ValueError(f"input should be {listed}")
    return name


def enum_of(registry: dict):
    """A json_schema_extra hook: the registry's names as the field's enum (what an editor
    offers), read when the schema is made."""
    return lambda schema: schema.update(enum=list(registry))

"""Reading YAML strictly: UTF-8 only, plain data only, no duplicate keys, YAML 1.2 floats."""

from __future__ import annotations

import re
from pathlib import Path

import yaml

from .errors import InputError

MAX_BYTES = 1_000_000


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys and reads `1e-8` as a float (YAML 1.2)."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen = set()
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=deep)
                if isinstance(key, (list, dict)):
                    raise yaml.constructor.ConstructorError(
                        None, None, "a key must be a plain value", key_node.start_mark)
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"duplicate key {key!r}", key_node.start_mark)
                seen.add(key)
        return super().construct_mapping(node, deep=deep)


_StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def read_yaml(path: str | Path, kind: str = "problem file"):
    """Load a YAML file of plain data, or raise InputError naming the file."""
    path = Path(path)
    source = str(path)
    if not path.exists():
        raise InputError(source, "", f"no such {kind}")
    if path.is_dir():
        raise InputError(source, "", f"is a folder, expected a {kind}")
    try:
        raw = path.read_bytes()
    except OSError as error:
        raise InputError(source, "", f"cannot be read ({error.strerror})") from None
    if len(raw) > MAX_BYTES:
        raise InputError(source, "", f"is {len(raw)} bytes, larger than {MAX_BYTES}")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise InputError(source, "", f"is not UTF-8 text (byte {error.start})") from None
    if not text.strip():
        raise InputError(source, "", f"is empty, expected a {kind}")
    try:
        data = yaml.load(text, Loader=_StrictLoader)  # noqa: S506 - strict SafeLoader subclass
    except yaml.YAMLError as error:
        raise InputError(source, "", f"invalid YAML: {_yaml_message(error)}") from None
    except RecursionError:
        raise InputError(source, "", "invalid YAML: nested too deeply") from None
    if data is None:
        raise InputError(source, "", f"is empty (only comments), expected a {kind}")
    if not isinstance(data, dict):
        raise InputError(source, "", f"expected a mapping of keys at the top of the {kind}, "
                         f"got {type(data).__name__}")
    return data


def _yaml_message(error: yaml.YAMLError) -> str:
    problem = getattr(error, "problem", None) or str(error).splitlines()[0]
    mark = getattr(error, "problem_mark", None)
    where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
    return f"{problem}{where}".replace("\n", " ")

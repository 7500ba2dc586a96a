"""Reading YAML strictly: UTF-8 only, plain data only, no duplicate keys, YAML 1.2 floats."""

from __future__ import annotations

import re
import stat
from pathlib import Path

import yaml

from ..errors import InputError

MAX_BYTES = 1_000_000
MAX_DIGITS = 40  # a seed has at most 20; Python refuses to read more than 4300


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader with the YAML 1.2 core schema: no duplicate keys, and plain scalars
    resolved as YAML 1.2 does (`1e-8` is a float; `1:30`, `0x10`, `1_000`, `yes`, `on`
    and `<<` are strings, which the schema then refuses where a number or a boolean is
    expected, instead of YAML 1.1's silent 90, 16, 1000, true)."""

    yaml_implicit_resolvers: dict = {}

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

    def construct_yaml_int(self, node):
        value = self.construct_scalar(node)
        if len(value.lstrip("+-")) > MAX_DIGITS:
            raise yaml.constructor.ConstructorError(
                None, None, f"an integer with more than {MAX_DIGITS} digits", node.start_mark)
        return int(value)


_StrictLoader.add_constructor("tag:yaml.org,2002:int", _StrictLoader.construct_yaml_int)
for _tag, _pattern, _first in [
    ("tag:yaml.org,2002:bool", r"^(?:true|True|TRUE|false|False|FALSE)$", "tTfF"),
    ("tag:yaml.org,2002:null", r"^(?:~|null|Null|NULL|)$", ["~", "n", "N", ""]),
    ("tag:yaml.org,2002:int", r"^[-+]?[0-9]+$", "-+0123456789"),
    ("tag:yaml.org,2002:float",
     r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
     r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$", "-+0123456789."),
]:
    _StrictLoader.add_implicit_resolver(_tag, re.compile(_pattern), list(_first))


def read_yaml(path: str | Path, kind: str = "problem file"):
    """Load a YAML file of plain data, or raise InputError naming the file."""
    path = Path(path)
    source = str(path)
    try:
        info = path.stat()  # never opens it: a FIFO or a device must not block or stream
    except FileNotFoundError:
        raise InputError(source, "", f"no such {kind}") from None
    except OSError as error:
        raise InputError(source, "", f"cannot be read ({error.strerror})") from None
    if stat.S_ISDIR(info.st_mode):
        raise InputError(source, "", f"is a folder, expected a {kind}")
    if not stat.S_ISREG(info.st_mode):
        raise InputError(source, "", f"is not a regular file, expected a {kind}")
    if info.st_size > MAX_BYTES:
        raise InputError(source, "", f"is {info.st_size} bytes, larger than {MAX_BYTES}")
    try:
        with open(path, "rb") as handle:
            raw = handle.read(MAX_BYTES + 1)  # the file may have grown since stat
    except OSError as error:
        raise InputError(source, "", f"cannot be read ({error.strerror})") from None
    if len(raw) > MAX_BYTES:
        raise InputError(source, "", f"is larger than {MAX_BYTES} bytes")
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

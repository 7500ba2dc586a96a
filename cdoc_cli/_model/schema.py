"""The JSON Schema of a problem file (`cdoc schema`, docs/problem.schema.json): one phase
(spec.ProblemSpec) or several (phases.PhasedFileSpec)."""

from __future__ import annotations

from .phases import PhasedFileSpec
from .spec import SCHEMA_URL, ProblemSpec, _field_docstrings


def json_schema() -> dict:
    """The JSON Schema of a problem file (`cdoc schema`, docs/problem.schema.json): every
    key with its type, default and description. It checks what a schema can; cdoc checks
    the rest (names, expressions, bounds) when it reads the file."""
    def tidy(node):
        if isinstance(node, dict):
            return {key: " ".join(value.split()) if key == "description" and
                    isinstance(value, str) else tidy(value) for key, value in node.items()}
        return [tidy(item) for item in node] if isinstance(node, list) else node

    single = ProblemSpec.model_json_schema()
    phased = PhasedFileSpec.model_json_schema()
    definitions = {**single.pop("$defs", {}), **phased.pop("$defs", {})}
    definitions["ProblemSpec"], definitions["PhasedFileSpec"] = single, phased
    docstrings = _field_docstrings()
    for model in definitions.values():
        for name, field in model.get("properties", {}).items():
            text = docstrings.get((str(model.get("title", "")), name))
            if text and "description" not in field:
                field["description"] = text
    return {"$schema": SCHEMA_URL, "title": "cdoc problem file",
            "description": "One phase (format 1 and its extensions), or several phases "
            "(`phases:`, docs/phases.md).",
            "anyOf": [{"$ref": "#/$defs/ProblemSpec"}, {"$ref": "#/$defs/PhasedFileSpec"}],
            "$defs": tidy(definitions)}

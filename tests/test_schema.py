"""The JSON Schema of the problem file (issue 14): in sync with the code, true of every
shipped problem, and strict where an editor should warn."""

import json

import jsonschema
import pytest
from conftest import ROOT

from cdoc_cli._model.schema import json_schema
from cdoc_cli._model.yamlfile import read_yaml

COMMITTED = ROOT / "docs" / "problem.schema.json"
PROBLEMS = sorted((ROOT / "problems").rglob("*.yaml"))
TEST_PROBLEMS = sorted((ROOT / "tests" / "problems").glob("*.yaml"))


@pytest.fixture(scope="module")
def validator():
    schema = json.loads(COMMITTED.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_the_committed_schema_is_the_codes(cli):
    # regenerate with: cdoc schema > docs/problem.schema.json
    assert json.loads(COMMITTED.read_text()) == json_schema()
    code, out, _ = cli("schema")
    assert code == 0 and json.loads(out) == json_schema()


def test_every_key_has_a_description():
    def walk(node, path):
        if isinstance(node, dict):
            for name, value in node.get("properties", {}).items():
                assert value.get("description"), f"{path}.{name}"
            for key, value in node.items():
                walk(value, f"{path}.{key}")

    walk(json_schema(), "")


@pytest.mark.parametrize("path", PROBLEMS + TEST_PROBLEMS, ids=lambda p: p.stem)
def test_every_shipped_problem_validates(validator, path):
    validator.validate(read_yaml(path))


@pytest.mark.parametrize("path", PROBLEMS, ids=lambda p: p.stem)
def test_every_problem_names_the_schema_for_editors(path):
    first = path.read_text().splitlines()[0]
    assert first.startswith("# yaml-language-server: $schema=")
    target = (path.parent / first.split("$schema=")[1]).resolve()
    assert target == COMMITTED.resolve()


@pytest.mark.parametrize("change, where", [
    (lambda d: d["states"]["x1"].update(intial=0.0), "intial"),  # a misspelt key
    (lambda d: d.update(dynamcs=d.pop("dynamics")), "dynamcs"),
    (lambda d: d["montecarlo"].update(samples="many"), "many"),  # a wrong type
    (lambda d: d["time"].update(final={"lower": 0.5}), "guess"),  # a free tf needs a guess
    (lambda d: d["desensitize"].update(method="adjoint"), "adjoint"),
])
def test_the_schema_refuses_what_cdoc_refuses(validator, change, where):
    data = read_yaml(ROOT / "problems" / "zermelo.yaml")
    change(data)
    errors = list(validator.iter_errors(data))

    def messages(error):  # with those of the alternatives of a oneOf
        yield error.message
        for inner in error.context or []:
            yield from messages(inner)

    assert errors and any(where in m for e in errors for m in messages(e)), errors

"""The package's layers (issue 34, item 6): every import a module makes at run time, at
module level or inside a function, goes to its own subpackage or to one below it, and no
modules import each other in a cycle. Read from the import statements themselves
(`ast`), so a new arrow up fails here before it is a circular import somewhere else.
Imports under `if TYPE_CHECKING:` are annotations, not arrows, and the registries that
name a module by string (formulations/, schemes.py) are not imports."""

import ast
from pathlib import Path

from conftest import ROOT

PACKAGE = ROOT / "cdoc_cli"
# low to high: a module may import its own layer and those before it
LAYERS = [{"errors", "lifetime", "progress", "safefs", "_version"}, {"_model"},
          {"_numerics"}, {"_replay"}, {"_outputs"}, {"_studies"}, {"api"}, {"(top)"},
          {"cli"}, {"__main__"}]
RANK = {name: rank for rank, names in enumerate(LAYERS) for name in names}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path) -> set[str]:
    """The cdoc_cli modules `path` imports at run time."""
    tree = ast.parse(path.read_text())
    annotations = {id(node) for block in ast.walk(tree) if isinstance(block, ast.If)
                   and getattr(block.test, "id", None) == "TYPE_CHECKING"
                   for node in ast.walk(block)}
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if id(node) in annotations:
            continue
        if isinstance(node, ast.ImportFrom):
            base = package.split(".")[:len(package.split(".")) - node.level + 1] \
                if node.level else []
            target = ".".join(base + ([node.module] if node.module else []))
            for alias in node.names:  # `from . import api` imports a module
                candidate = f"{target}.{alias.name}"
                if (ROOT / (candidate.replace(".", "/") + ".py")).exists() or \
                        (ROOT / candidate.replace(".", "/")).is_dir():
                    found.add(candidate)
                else:
                    found.add(target)
        elif isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
    return {target for target in found if target.split(".")[0] == "cdoc_cli"}


def layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "(top)"


GRAPH = {module_name(path): imports(path) for path in sorted(PACKAGE.rglob("*.py"))}


def test_every_subpackage_has_its_layer():
    assert {layer(module) for module in GRAPH} <= set(RANK)


def test_no_import_runs_up_a_layer():
    upward = sorted(f"{module} -> {target}" for module, targets in GRAPH.items()
                    for target in targets if RANK[layer(target)] > RANK[layer(module)])
    assert not upward, upward


def test_no_modules_import_each_other_in_a_cycle():
    graph = {module: {t for t in targets if t in GRAPH and t != module}
             for module, targets in GRAPH.items()}
    cycles, index, low, stack, on_stack = [], {}, {}, [], set()

    def visit(module):  # Tarjan's strongly connected components
        index[module] = low[module] = len(index)
        stack.append(module)
        on_stack.add(module)
        for target in graph[module]:
            if target not in index:
                visit(target)
                low[module] = min(low[module], low[target])
            elif target in on_stack:
                low[module] = min(low[module], index[target])
        if low[module] == index[module]:
            component = []
            while True:
                top = stack.pop()
                on_stack.discard(top)
                component.append(top)
                if top == module:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for module in sorted(graph):
        if module not in index:
            visit(module)
    assert not cycles, cycles


def test_the_check_sees_an_arrow_up(tmp_path, monkeypatch):
    """The reader finds a function-level import that runs up (so the checks can fail)."""
    probe = PACKAGE / "_model" / "problem.py"
    text = probe.read_text() + "\n\ndef _probe():\n    from .._studies import study\n"
    fake = tmp_path / "cdoc_cli" / "_model" / "problem.py"
    fake.parent.mkdir(parents=True)
    fake.write_text(text)
    monkeypatch.setattr("test_layers.ROOT", tmp_path)
    (tmp_path / "cdoc_cli" / "_studies").mkdir()
    (tmp_path / "cdoc_cli" / "_studies" / "study.py").write_text("")
    assert "cdoc_cli._studies.study" in imports(fake)


def test_the_architecture_page_names_every_module():
    page = (ROOT / "docs" / "architecture.md").read_text()
    missing = [path.relative_to(PACKAGE).as_posix() for path in sorted(PACKAGE.rglob("*.py"))
               if path.name != "__init__.py" and path.parent.name != "formulations"
               and f"`{path.stem}`" not in page]
    assert not missing, missing

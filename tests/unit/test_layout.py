"""The package layout is the pipeline: data flows one way, nothing hides an import or reaches a private name.

Stages, in the order data flows (README "Library"): the core modules (orbit,
constants, seeding, tables, provenance, config) -> io -> simulate and
photometry -> timedelays -> detection -> fitting -> survey -> validation, the
population statistics (population) and the one-star API (analysis).  A
module may import its own package and the packages before it, never one after.
"""

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PACKAGE = REPO / "phasemod"

RANK = {"io": 1, "simulate": 2, "photometry": 2, "timedelays": 3, "detection": 4, "fitting": 5,
        "survey": 6, "validation": 7, "analysis": 7, "population": 7}
# The package's __init__ may import the one-star API (phasemod.analysis) lazily: `import phasemod`
# must stay light for the workflow, which imports it in every job.
LAZY_MODULES = {"phasemod"}
# Third-party modules that may be imported inside a function: optional or heavy, needed by few calls.
# arviz: optional (the test extra), seconds to import, needed only by phasemod.fitting.result.to_arviz.
LAZY_OK = {"matplotlib", "finufft", "duckdb", "arviz"}


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(REPO).with_suffix("")
        name = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
        yield name, path, ast.parse(path.read_text(), filename=str(path))


def _package(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in RANK else "core"


def _imports(tree):
    """(node, imported module) for every import in ``tree``.

    ``from phasemod.a import b`` imports the module ``phasemod.a.b`` where there is one, else ``phasemod.a``.
    """
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node, alias.name
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for alias in node.names:
                sub = f"{node.module}.{alias.name}"
                yield node, sub if sub in MODULE_NAMES or sub == "phasemod.__version__" else node.module


def _function_bodies(tree):
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield node


MODULES = list(_modules())
MODULE_NAMES = {m[0] for m in MODULES}


@pytest.mark.parametrize("name, path, tree", MODULES, ids=[m[0] for m in MODULES])
def test_data_flows_one_way(name, path, tree):
    if name in LAZY_MODULES:  # its one lazy import runs on first use, after everything is loaded
        tree = ast.Module(body=[n for n in tree.body if not isinstance(n, ast.FunctionDef)], type_ignores=[])
    own = _package(name)
    rank = RANK.get(own, 0)
    for node, target in _imports(tree):
        if not target.startswith("phasemod.") or target == "phasemod.__version__":
            continue
        other = _package(target)
        if other == own:
            continue
        assert RANK.get(other, 0) < rank or (other == "core"), (
            f"{path.relative_to(REPO)}:{node.lineno} ({own}) imports {target} ({other}): data flows "
            f"core -> io -> simulate/photometry -> timedelays -> detection -> fitting -> survey -> validation")


@pytest.mark.parametrize("name, path, tree", MODULES, ids=[m[0] for m in MODULES])
def test_no_imports_hidden_in_functions(name, path, tree):
    if name in LAZY_MODULES:
        return
    for func in _function_bodies(tree):
        for node, target in _imports(func):
            assert target.split(".")[0] in LAZY_OK, (
                f"{path.relative_to(REPO)}:{node.lineno}: `{target}` imported inside {func.name}(); "
                "import it at the top of the module")


def _private_uses(tree):
    """Uses of another module's underscore names: ``from phasemod.x import _y`` and ``x._y`` on an imported module."""
    aliases = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("phasemod"):
            for alias in node.names:
                if alias.name.startswith("_") and not alias.name.startswith("__"):
                    yield node.lineno, f"{node.module}.{alias.name}"
                aliases.add(alias.asname or alias.name)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("phasemod"):
                    aliases.add(alias.asname or alias.name.split(".")[0])
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            base = node.value
            while isinstance(base, ast.Attribute):
                base = base.value
            if isinstance(base, ast.Name) and base.id in aliases:
                yield node.lineno, f"{ast.unparse(node)}"


CODE = [p for d in ("phasemod", "tests", "scripts", "benchmarks", "docs") for p in sorted((REPO / d).rglob("*.py"))]


@pytest.mark.parametrize("path", CODE, ids=[str(p.relative_to(REPO)) for p in CODE])
def test_no_module_uses_another_modules_private_names(path):
    uses = list(_private_uses(ast.parse(path.read_text(), filename=str(path))))
    assert not uses, f"{path.relative_to(REPO)} uses private names of phasemod modules: {uses}"


def test_no_import_cycles():
    # module-level imports only (an import inside a function runs later, and is refused above)
    graph = {}
    for name, _, tree in MODULES:
        top = ast.Module(body=[n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))], type_ignores=[])
        graph[name] = {t for _, t in _imports(top) if t in MODULE_NAMES and t != name}
    seen, stack = {}, []

    def visit(n):
        seen[n] = "open"
        stack.append(n)
        for d in sorted(graph.get(n, ())):
            if seen.get(d) == "open":
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(d):] + [d]))
            if d not in seen:
                visit(d)
        seen[n] = "done"
        stack.pop()

    for n in sorted(graph):
        if n not in seen:
            visit(n)

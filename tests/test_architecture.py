"""The layout's rules, read from the code itself (issue 20): no import circle anywhere in the two
packages, function-local imports included; ``report`` renders and never imports ``viewer`` or
another renderer; nothing below the application layer imports it; no module over 600 lines; no
private name taken across modules; one error base class that is not a ``ValueError``."""
from __future__ import annotations

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("mlg_pin", "continuation")
MAX_LINES = 600


def _modules() -> dict[str, pathlib.Path]:
    out = {}
    for pkg in PACKAGES:
        for f in sorted((ROOT / pkg).rglob("*.py")):
            rel = f.relative_to(ROOT).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = f
    return out


MODULES = _modules()


def _is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def _resolve(module: str, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".")
    if not _is_package(module):
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(module: str) -> list[tuple[str, list[str], int]]:
    """(imported module, names taken from it, line) for every import in the file, at any depth."""
    tree = ast.parse(MODULES[module].read_text())
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] in PACKAGES:
                    found.append((a.name, [], node.lineno))
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(module, node)
            if target.split(".")[0] not in PACKAGES:
                continue
            names = []
            for a in node.names:
                sub = f"{target}.{a.name}"
                if sub in MODULES:           # "from . import units": the module units
                    found.append((sub, [], node.lineno))
                else:
                    names.append(a.name)
            if names:
                found.append((target, names, node.lineno))
    return found


def _graph() -> dict[str, set[str]]:
    graph = {}
    for m in MODULES:
        deps = set()
        for target, _, _ in _imports(m):
            # an import of a.b.c loads a and a.b first: the arrow that matters is to the module named
            while target and target not in MODULES:
                target = target.rpartition(".")[0]
            if target and target != m:
                deps.add(target)
        graph[m] = deps
    return graph


def _circles(graph) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_circle_finder_finds_a_circle():
    # the oracle of the test below, on a graph whose answer is known
    assert _circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _circles({"a": {"b"}, "b": set()}) == []


def test_no_import_circle_in_the_whole_tree_function_local_imports_included():
    graph = _graph()
    # a package's __init__ that re-exports its modules is a door, not a room: an arrow into it from
    # one of its own modules would close a circle through the re-export, so it is counted
    circles = _circles(graph)
    assert not circles, "import circles: " + "; ".join(" <-> ".join(c) for c in circles)


def test_continuation_imports_nothing_of_mlg_pin():
    bad = [f"{m}:{line}" for m in MODULES if m.startswith("continuation")
           for target, _, line in _imports(m) if target.startswith("mlg_pin")]
    assert not bad, bad


def test_report_renders_and_imports_neither_viewer_nor_application_nor_another_renderer():
    shared = {"mlg_pin.report", "mlg_pin.report.schema", "mlg_pin.report.text"}
    bad = []
    for m in MODULES:
        if not m.startswith("mlg_pin.report."):
            continue
        for target, _, line in _imports(m):
            if target.startswith(("mlg_pin.viewer", "mlg_pin.app", "mlg_pin.cli")):
                bad.append(f"{m}:{line} -> {target}")
            elif target.startswith("mlg_pin.report.") and target not in shared and m not in shared:
                bad.append(f"{m}:{line} -> {target}")
    assert not bad, bad


def test_nothing_below_the_application_layer_imports_it():
    above = ("mlg_pin.app", "mlg_pin.cli", "mlg_pin.entry")
    bad = [f"{m}:{line} -> {target}" for m in MODULES if not m.startswith(above) and m != "mlg_pin"
           for target, _, line in _imports(m) if target.startswith(above)]
    assert not bad, bad


@pytest.mark.parametrize("module", sorted(MODULES))
def test_one_job_per_module_at_most_600_lines(module):
    n = len(MODULES[module].read_text().splitlines())
    assert n <= MAX_LINES, f"{MODULES[module].relative_to(ROOT)} has {n} lines (at most {MAX_LINES})"


def test_no_private_name_is_taken_across_modules():
    bad = []
    for m in MODULES:
        tree = ast.parse(MODULES[m].read_text())
        aliases = {}
        for target, names, line in _imports(m):
            for n in names:
                if n.startswith("_") and not n.startswith("__"):
                    bad.append(f"{m}:{line} takes {target}.{n}")
        # module objects imported under a name: their private attributes are private too
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                target = _resolve(m, node)
                for a in node.names:
                    if f"{target}.{a.name}" in MODULES:
                        aliases[a.asname or a.name] = f"{target}.{a.name}"
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.name in MODULES and a.asname:
                        aliases[a.asname] = a.name
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                    and node.value.id in aliases and node.attr.startswith("_")
                    and not node.attr.startswith("__")):
                bad.append(f"{m}:{node.lineno} uses {aliases[node.value.id]}.{node.attr}")
    assert not bad, bad


def test_one_error_base_class_and_it_is_not_a_value_error():
    import mlg_pin.errors as errors
    base = errors.MlgError
    assert not issubclass(base, ValueError)
    for name in dir(errors):
        obj = getattr(errors, name)
        if isinstance(obj, type) and issubclass(obj, Exception) and obj.__module__ == errors.__name__:
            assert issubclass(obj, base), name
    # the errors raised on purpose elsewhere in the package are in the hierarchy too
    # a worker's traceback carried to the parent is a bug report, not a user's mistake: it stays out
    carriers = {"RemoteTraceback", "MlgError"}
    missing = []
    for m, f in MODULES.items():
        if not m.startswith("mlg_pin"):
            continue
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ClassDef):
                bases = {b.id if isinstance(b, ast.Name) else getattr(b, "attr", "") for b in node.bases}
                if bases & {"Exception", "ValueError", "RuntimeError", "TypeError"} and node.name not in carriers:
                    missing.append(f"{m}.{node.name}")
    assert not missing, f"error classes outside the hierarchy: {missing}"

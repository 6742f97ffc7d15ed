"""The layers are in the folders, and imports run only downward.

Every import of the product code (also those inside functions) is read from the source
with :mod:`ast`; a module may import from its own layer or a lower one, never a higher
one, and no set of modules may import each other in a cycle. The node packages import
only the layers under them (``rig.base``, ``rig.runtime``), never one another: only the
plant is emulated, so a real rig's driver can replace ``robot_sim_node`` alone.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
NODE_PACKAGES = ("robot_sim_node", "encoder_node", "controller_node")
#: Bottom to top; a module's layer is the longest prefix of its dotted name listed here.
LAYERS = (
    ("rig.base",),
    ("rig.runtime",),
    NODE_PACKAGES,
    ("rig.bags",),
    ("rig.analysis",),
    ("rig.engines",),
    ("rig.studies",),
    ("rig.cli",),
)
PACKAGES = ("rig", *NODE_PACKAGES)


def product_modules() -> dict:
    """{dotted module name: path} of every product module."""
    out = {}
    for pkg in PACKAGES:
        for path in sorted((REPO / pkg).rglob("*.py")):
            parts = list(path.relative_to(REPO).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


MODULES = product_modules()


def layer_of(module: str) -> int | None:
    best, rank = -1, None
    for i, prefixes in enumerate(LAYERS):
        for p in prefixes:
            if (module == p or module.startswith(p + ".")) and len(p) > best:
                best, rank = len(p), i
    return rank


def _resolve(module: str, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    is_pkg = MODULES[module].name == "__init__.py"
    base = module.split(".")[: len(module.split(".")) - node.level + (1 if is_pkg else 0)]
    return ".".join(base + ([node.module] if node.module else []))


def imports_of(module: str) -> set:
    """The product modules that ``module`` imports (anywhere in its source)."""
    tree = ast.parse(MODULES[module].read_text(), filename=str(MODULES[module]))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            src = _resolve(module, node)
            names = [f"{src}.{a.name}" if f"{src}.{a.name}" in MODULES else src for a in node.names]
        else:
            continue
        for name in names:
            while name and name not in MODULES:
                name = name.rpartition(".")[0]
            if name and name != module:
                found.add(name)
    return found


GRAPH = {m: imports_of(m) for m in MODULES}


def test_every_product_module_has_a_layer():
    assert [m for m in MODULES if m != "rig" and layer_of(m) is None] == []


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m != "rig"))
def test_imports_run_downward(module):
    mine = layer_of(module)
    upward = sorted(t for t in GRAPH[module] if t != "rig" and layer_of(t) > mine)
    assert upward == [], f"{module} (layer {LAYERS[mine]}) imports from higher layers: {upward}"


@pytest.mark.parametrize("package", NODE_PACKAGES)
def test_node_packages_do_not_import_each_other(package):
    others = sorted(
        t
        for m in MODULES
        if m.split(".")[0] == package
        for t in GRAPH[m]
        if t.split(".")[0] in NODE_PACKAGES and t.split(".")[0] != package
    )
    assert others == [], f"{package} imports another node package: {others}"


def _cycles(graph: dict) -> list:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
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


def test_no_import_cycles():
    # A package's __init__ re-exporting its modules is not a cycle of concerns: leave it out.
    graph = {m: {t for t in ts if not MODULES[t].name == "__init__.py"} for m, ts in GRAPH.items()}
    assert _cycles(graph) == []


def test_the_checker_sees_an_upward_import():
    """The test above can fail: a node package importing the engines is an upward import."""
    tree = ast.parse("from rig.engines.batch import run_experiment\n")
    node = tree.body[0]
    assert layer_of(node.module) > layer_of("controller_node.node")
    assert _cycles({"a": {"b"}, "b": {"a"}}) == [["a", "b"]]

"""The layering of docs/architecture.md, read from the code: import-linter's contracts and no import circles."""

from pathlib import Path

import grimp

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("toolkit", "filters", "remesh", "geometryimage", "symsphere")


def test_layers_contracts_hold(monkeypatch):
    from importlinter.cli import lint_imports

    monkeypatch.chdir(REPO)
    assert lint_imports(config_filename=str(REPO / "pyproject.toml"), no_cache=True) == 0, "see lint-imports"


def _strongly_connected(graph):
    """Tarjan's components of more than one module (the import circles)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.find_modules_directly_imported_by(v):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph.modules):
        if v not in index:
            visit(v)
    return out


def test_no_import_circles():
    graph = grimp.build_graph(*PACKAGES, include_external_packages=False)
    # a package's __init__ importing its own submodules is not a circle between topics
    for pkg in list(graph.modules):
        for child in graph.find_children(pkg):
            if graph.direct_import_exists(importer=pkg, imported=child):
                graph.remove_import(importer=pkg, imported=child)
    assert _strongly_connected(graph) == []


def test_a_circle_is_found():
    # the checker itself: two modules importing each other make one component
    g = grimp.ImportGraph()
    for m in ("a", "a.x", "a.y"):
        g.add_module(m)
    g.add_import(importer="a.x", imported="a.y")
    g.add_import(importer="a.y", imported="a.x")
    assert _strongly_connected(g) == [["a.x", "a.y"]]

"""Every graph script shipped (tests/graphs/*.toml, examples/*.toml) validates and runs end to end."""

from pathlib import Path

import pytest

from toolkit import shapes
from toolkit.graph import Graph
from toolkit.io import write_mesh
from toolkit.validate import topology

REPO = Path(__file__).resolve().parents[2]
GRAPHS = sorted((REPO / "tests" / "graphs").glob("*.toml"))
EXAMPLES = sorted((REPO / "examples").glob("*.toml"))


def _redirect_writes(g: Graph, folder: Path) -> None:
    for node in g.nodes.values():
        if "path" in node.params and node.type != "read":
            node.params["path"] = str(folder / Path(node.params["path"]).name)


@pytest.mark.parametrize("path", GRAPHS, ids=[p.name for p in GRAPHS])
def test_test_graphs_run_on_an_ellipsoid(path, tmp_path):
    mesh = shapes.ellipsoid((1.5, 1.0, 0.7), level=2)
    write_mesh(mesh.replace(vertex_attrs={}), tmp_path / "in.ply")
    g = Graph.load(str(path))
    g.validate()
    for node in g.nodes.values():
        if node.type == "read":
            node.params["path"] = str(tmp_path / "in.ply")
    _redirect_writes(g, tmp_path)
    result = g.run()
    for nid in result.order:
        assert topology(result.mesh(nid)).is_closed_genus0


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_example_graphs_run(path, tmp_path):
    g = Graph.load(str(path))
    _redirect_writes(g, tmp_path)
    result = g.run()
    written = [p for p in tmp_path.iterdir() if not p.name.endswith(".provenance.json")]
    assert written and all((tmp_path / f"{p.name}.provenance.json").exists() for p in written)
    assert result.reports

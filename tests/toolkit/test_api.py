import numpy as np

from toolkit import shapes
from toolkit.api import MeshSet
from toolkit.graph import Graph
from toolkit.io import read_mesh, write_mesh


def test_meshset_records_a_graph_that_reproduces_the_result(tmp_path):
    s = shapes.icosphere(2)
    write_mesh(s.replace(faces=s.faces[:, ::-1]), tmp_path / "in.ply")
    ms = MeshSet()
    ms.load(tmp_path / "in.ply")
    report = ms.apply_filter("mesh_repair")
    assert report["changes"]["flipped_inward_faces"] == s.n_faces
    ms.save(tmp_path / "a.ply")
    g = Graph.loads(ms.graph.to_toml())
    g.set(list(g.nodes)[-1], "path", str(tmp_path / "b.ply"))
    g.run()
    np.testing.assert_array_equal(read_mesh(tmp_path / "a.ply").faces, read_mesh(tmp_path / "b.ply").faces)
    assert [n.type for n in g.nodes.values()] == ["read", "mesh_repair", "write"]

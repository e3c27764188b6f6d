import json

import numpy as np
import pytest

from toolkit import shapes
from toolkit.errors import FilterRuntimeError, GraphError, MeshIOError, MeshValidationError, ParamError
from toolkit.graph import Graph
from toolkit.io import read_mesh, write_mesh


@pytest.fixture
def sphere_file(tmp_path):
    path = tmp_path / "ball.ply"
    write_mesh(shapes.icosphere(2), path)
    return path


def _graph_text(out="out.ply", extra=""):
    return f"""
schema = 1

[[node]]
id = "scan"
type = "read"
params = {{ path = "ball.ply" }}

[[node]]
id = "fixed"
type = "mesh_repair"
inputs = ["scan"]
params = {{ max_hole_edges = 10{extra} }}

[[node]]
id = "save"
type = "write"
inputs = ["fixed"]
params = {{ path = "{out}" }}
"""


def test_runs_and_writes_provenance(tmp_path, sphere_file):
    gpath = tmp_path / "g.toml"
    gpath.write_text(_graph_text())
    result = Graph.load(str(gpath)).run()
    assert result.order == ["scan", "fixed", "save"]
    out = read_mesh(tmp_path / "out.ply")
    np.testing.assert_allclose(out.vertices, shapes.icosphere(2).vertices)
    prov = json.loads((tmp_path / "out.ply.provenance.json").read_text())
    assert prov["node"] == "save" and prov["type"] == "write@1"
    assert prov["params"]["path"] == "out.ply"  # as written
    assert prov["resolved"]["path"] == str(tmp_path / "out.ply")
    assert prov["input_fingerprints"] == [out.fingerprint]
    assert Graph.loads(prov["graph"]).to_toml() == Graph.load(str(gpath)).to_toml()
    assert all(r["run_seconds"] >= 0 for r in result.reports.values())


def test_misspelt_parameter_rejected_before_anything_runs(tmp_path, sphere_file):
    gpath = tmp_path / "g.toml"
    gpath.write_text(_graph_text().replace("max_hole_edges", "max_hole_edgse"))
    with pytest.raises(GraphError) as err:
        Graph.load(str(gpath)).run()
    msg = str(err.value)
    assert msg.startswith("g.toml: node 'fixed' (mesh_repair): unknown parameter 'max_hole_edgse'")
    assert "did you mean 'max_hole_edges'" in msg
    assert not (tmp_path / "out.ply").exists()


def test_unknown_type_and_key(tmp_path):
    g = Graph("g.toml").add("scan", "raed", path="x.ply")
    with pytest.raises(GraphError, match="node 'scan' \\(raed\\): unknown type 'raed'; did you mean 'read'"):
        g.validate()
    with pytest.raises(GraphError, match="unknown key 'input'; did you mean 'inputs'"):
        Graph.loads('[[node]]\nid = "a"\ntype = "read"\ninput = []\n', "g.toml")
    with pytest.raises(GraphError, match="unknown top-level key 'nodes'"):
        Graph.loads('[[nodes]]\nid = "a"\n', "g.toml")
    with pytest.raises(GraphError, match="invalid TOML"):
        Graph.loads("[[node]\n", "g.toml")


def test_type_and_range_errors(sphere_file):
    g = Graph().add("scan", "read", path=str(sphere_file)).add("fixed", "mesh_repair", ["scan"], max_hole_edges=-3)
    with pytest.raises(ParamError, match="node 'fixed' \\(mesh_repair\\): max_hole_edges = -3: must be >= 0"):
        g.validate()
    g.set("fixed", "max_hole_edges", "many")
    with pytest.raises(ParamError, match="must be an integer"):
        g.validate()


def test_ports_arity_cycles():
    g = Graph().add("a", "mesh_check", ["b"]).add("b", "mesh_check", ["a"])
    with pytest.raises(GraphError, match="cycle"):
        g.validate()
    g2 = Graph().add("a", "read", path="x.ply").add("b", "mesh_check", ["a", "a"])
    with pytest.raises(GraphError, match="takes 1 input"):
        g2.validate()
    g3 = Graph().add("a", "read", path="x.ply").add("b", "mesh_check", ["a.nope"])
    with pytest.raises(GraphError, match="has no output 'nope'"):
        g3.validate()
    g4 = Graph().add("a", "read", path="x.ply").add("b", "mesh_check", ["c"])
    with pytest.raises(GraphError, match="unknown node 'c'"):
        g4.validate()


def test_required_attribute_checked_statically():
    from toolkit import registry

    needing = [s for s in registry.all_specs() if s.requires]
    assert needing, "a filter that requires attributes (remesh_uniform requires 'sphere')"
    spec = needing[0]
    g = Graph().add("a", "read", path="x.ply").add("r", "mesh_repair", ["a"]).add("n", spec.id, ["r"])
    with pytest.raises(GraphError, match="requires attribute"):
        g.validate()


def test_python_builder_round_trips_through_toml(tmp_path, sphere_file):
    g = Graph().add("scan", "read", path=str(sphere_file)).add("fixed", "mesh_repair", ["scan"], max_hole_edges=5)
    g.add("save", "write", ["fixed"], path=str(tmp_path / "o.ply"), force=True)
    text = g.to_toml()
    g2 = Graph.loads(text)
    assert g2.to_toml() == text
    # force is the command line's to give: it is not written to, nor read from, a graph file
    assert [n.params for n in g2.nodes.values()] == [
        {k: v for k, v in n.params.items() if k != "force"} for n in g.nodes.values()
    ]
    head, sep, tail = text.rpartition("[node.params]\n")
    with pytest.raises(GraphError, match="node #3 'save': force = true: a graph file cannot"):
        Graph.loads(head + sep + "force = true\n" + tail)


def test_writes_never_replace_what_the_graph_reads(tmp_path, sphere_file):
    link = tmp_path / "link.ply"
    link.symlink_to(sphere_file)
    for target in (sphere_file, link, tmp_path / ".." / tmp_path.name / "link.ply"):
        g = Graph().add("scan", "read", path=str(sphere_file)).add("save", "write", ["scan"], path=str(target))
        with pytest.raises(MeshIOError, match="is the input"):
            g.run(force=True)
    before = sphere_file.read_bytes()
    assert sphere_file.read_bytes() == before
    g = Graph().add("scan", "read", path=str(sphere_file))
    g.add("a", "write", ["scan"], path=str(tmp_path / "o.ply")).add("b", "write", ["scan"], path=str(tmp_path / "o.ply"))
    with pytest.raises(MeshIOError, match="the same file as"):
        g.validate()


def test_target_runs_only_ancestors(tmp_path, sphere_file):
    gpath = tmp_path / "g.toml"
    gpath.write_text(_graph_text())
    result = Graph.load(str(gpath)).run(["fixed"])
    assert result.order == ["scan", "fixed"]
    assert not (tmp_path / "out.ply").exists()


def test_node_failure_names_node(tmp_path):
    write_mesh(shapes.torus(), tmp_path / "t.ply")
    g = Graph(str(tmp_path / "g.toml")).add("scan", "read", path="t.ply").add("chk", "mesh_check", ["scan"])
    with pytest.raises(MeshValidationError, match="not genus 0"):
        g.run()


def test_percent_param_in_meshlab_node_resolves_per_mesh(sphere_file):
    g = Graph().add("scan", "read", path=str(sphere_file))
    g.add("remeshed", "meshlab.meshing_isotropic_explicit_remeshing", ["scan"], iterations=1, targetlen="10%")
    result = g.run()
    rep = result.reports["remeshed"]
    assert rep["written_params"]["targetlen"] == "10%"
    assert rep["resolved_params"]["targetlen"] == pytest.approx(0.1 * shapes.icosphere(2).bbox_diagonal)
    assert result.mesh("remeshed").n_faces > 0


def test_cache_reuses_unchanged_nodes_and_misses_on_change(tmp_path, sphere_file):
    from toolkit.cache import Cache

    cache = Cache(str(tmp_path / "cache"))
    g = Graph().add("scan", "read", path=str(sphere_file)).add("fixed", "mesh_repair", ["scan"], max_hole_edges=5)
    first = g.run(cache=cache)
    assert cache.misses == 1 and cache.hits == 0  # read is never cached
    second = g.run(cache=Cache(str(tmp_path / "cache")))  # a new process would see the disk copy
    assert second.reports["fixed"].get("cached") is True
    assert second.mesh("fixed").fingerprint == first.mesh("fixed").fingerprint
    g.set("fixed", "max_hole_edges", 6)
    third = g.run(cache=cache)
    assert not third.reports["fixed"].get("cached")


def test_declared_validity_rules_fail_in_validate(sphere_file):
    # a size that is not 2^k + 1, a level past the deepest one: rejected before anything runs,
    # naming the node, the filter and the parameter
    for node_type, param, value, rule in (
        ("geometry_image", "size", 12, "2\\^k \\+ 1"),
        ("geometry_image", "max_size", 100, "2\\^k \\+ 1"),
        ("remesh_uniform", "level", 9, "<= 8"),
    ):
        g = Graph()
        g.add("scan", "read", path=str(sphere_file))
        g.add("out", node_type, ["scan"], **{param: value})
        with pytest.raises(ParamError, match=f"node 'out' \\({node_type}\\): {param} = {value}: must be.*{rule}"):
            g.validate()
    g = Graph()
    g.add("scan", "read", path=str(sphere_file))
    g.add("out", "geometry_image", ["scan"], size=17)
    g.validate()


def test_the_engine_keeps_a_filters_own_report_keys():
    from toolkit.execute import run_filter, shown_params
    from toolkit.filterspec import FilterSpec
    from toolkit.params import Float, Int

    spec = FilterSpec(
        id="own_params",
        version=1,
        category="other",
        summary="reports its own settings",
        params=(Float("weight", default=0.5, min=0.0, max=1.0), Int("rounds", default=2)),
    )

    @spec.apply
    def _apply(mesh, p, progress):
        return mesh, {"params": {"weight": p.weight, "preset": {"gamma": 1.0, "clamp": 10}}, "rounds_done": p.rounds}

    _, rep = run_filter(spec, [shapes.icosphere(1)], {"weight": 0.25})
    assert rep["params"] == {"weight": 0.25, "preset": {"gamma": 1.0, "clamp": 10}}  # the filter's, untouched
    assert rep["written_params"] == {"weight": 0.25, "rounds": 2} == rep["resolved_params"]
    assert rep["rounds_done"] == 2 and rep["run_seconds"] >= 0
    assert shown_params(rep) == {"weight": 0.25, "rounds": 2, "preset": {"gamma": 1.0, "clamp": 10}}
    # a filter's own "seconds" (per stage, say) survives; one that reports an engine key is a bug, said at once
    spec.fn = lambda mesh, p, progress: (mesh, {"seconds": {"stage": 0.1}})
    assert run_filter(spec, [shapes.icosphere(1)], {})[1]["seconds"] == {"stage": 0.1}
    spec.fn = lambda mesh, p, progress: (mesh, {"run_seconds": 1.0})
    with pytest.raises(FilterRuntimeError, match="engine's key"):
        run_filter(spec, [shapes.icosphere(1)], {})

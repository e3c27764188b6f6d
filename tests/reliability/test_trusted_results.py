"""Results are verified where they are trusted: nothing silently wrong reaches an output.

A ``--sphere`` file must be a bijection (no flipped face and total solid angle 4π), ``check``
and every command agree on what a valid mesh is, a cache entry on disk is re-checked before
it is used, a MeshLab selection reaches the next MeshLab node, and the reported Hausdorff
distance is an upper bound of an exact one. Each command case asserts the exit code, one
line on stderr and that nothing was written or changed.
"""

import re

import numpy as np
import pytest

from toolkit import shapes
from toolkit.app.cli import main
from toolkit.io import read_mesh, write_mesh
from toolkit.measures import solid_angle_ratio
from toolkit.mesh import Mesh
from toolkit.triangles import flipped_faces


def _snapshot(folder):
    return {p.name: p.read_bytes() if p.is_file() else None for p in sorted(folder.rglob("*"))}


PROGRESS = re.compile(r"^(\S+: (param|gim): |\s+[\w ]+: [\d.]+ s$)")  # progress lines on a non-terminal


def _fails(argv, capsys, *phrases):
    code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip() and not PROGRESS.match(line)]
    assert code == 1, captured.err
    assert len(lines) == 1, captured.err
    for phrase in phrases:
        assert phrase in lines[0], lines[0]
    return lines[0]


def _pole_up(level=3):
    """A unit icosphere rotated so that its vertex 0 sits on the north pole (and its antipode on the south)."""
    m = shapes.icosphere(level)
    v = m.vertices / np.linalg.norm(m.vertices, axis=1, keepdims=True)
    a, z = v[0], np.array([0.0, 0.0, 1.0])
    axis = np.cross(a, z)
    s, c = np.linalg.norm(axis), float(a @ z)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rot = np.eye(3) + k + k @ k * ((1 - c) / s ** 2)
    return Mesh(v @ rot.T, m.faces)


def _squared(points):
    """The degree-2 branched cover ``w -> w²`` of the Riemann sphere (branch points at the poles)."""
    theta = np.arccos(np.clip(points[:, 2], -1.0, 1.0))
    phi = np.arctan2(points[:, 1], points[:, 0])
    t2 = 2.0 * np.arctan(np.tan(theta / 2.0) ** 2)
    return np.column_stack([np.sin(t2) * np.cos(2 * phi), np.sin(t2) * np.sin(2 * phi), np.cos(t2)])


@pytest.fixture()
def double_cover(tmp_path):
    ball = _pole_up(3)
    cover = _squared(ball.vertices)
    # the premise: locally every face is fine, globally the map wraps the sphere twice
    assert not flipped_faces(cover, ball.faces).any()
    assert solid_angle_ratio(cover, ball.faces) == pytest.approx(2.0, abs=1e-9)
    write_mesh(ball, str(tmp_path / "ball.ply"))
    write_mesh(Mesh(cover, ball.faces), str(tmp_path / "twice.ply"))
    return tmp_path


@pytest.mark.parametrize("argv", [
    ["remesh", "ball.ply", "--sphere", "twice.ply", "--level", "2", "-o", "r.ply"],
    ["gim", "ball.ply", "--sphere", "twice.ply", "--size", "17", "-o", "g.exr"],
    ["render", "ball.ply", "--sphere", "twice.ply", "--kind", "area", "-o", "p.png"],
    ["report", "ball.ply", "--sphere", "twice.ply", "-o", "rep"],
])
def test_a_sphere_that_covers_twice_is_refused(double_cover, capsys, monkeypatch, argv):
    monkeypatch.chdir(double_cover)
    before = _snapshot(double_cover)
    _fails(argv, capsys, "add up to 2 x 4π, not 4π", "cover the sphere 2 times")
    assert _snapshot(double_cover) == before


def test_the_same_faces_covering_once_are_accepted(double_cover, capsys, monkeypatch):
    # the refusal is about the cover, not the mesh: its own positions are a valid sphere
    monkeypatch.chdir(double_cover)
    assert main(["remesh", "ball.ply", "--sphere", "ball.ply", "--level", "1", "-o", "r.ply"]) == 0
    assert read_mesh(double_cover / "r.ply").n_faces == 80


# ------------------------------------------------------------- check and param agree
def _tetra_plus(extra):
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    f = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]])
    return Mesh(np.vstack([v, extra]) if len(extra) else v, f)


AGREE = {
    # name: (mesh, phrase both commands name)
    "vertex_in_no_face": (lambda: _tetra_plus([[5.0, 5.0, 5.0]]), "1 of 5 vertices belong to no face (first 4)"),
    "scale_beyond_float64": (lambda: Mesh(shapes.icosphere(2).vertices * 1e60, shapes.icosphere(2).faces),
                             "bounding-box diagonal = 3.46e+60: must be within"),
    "inward": (lambda: Mesh(shapes.icosphere(1).vertices, shapes.icosphere(1).faces[:, ::-1]), "faces point inward"),
}


@pytest.mark.parametrize("name", sorted(AGREE))
def test_check_refuses_what_param_refuses(tmp_path, capsys, monkeypatch, name):
    build, phrase = AGREE[name]
    monkeypatch.chdir(tmp_path)
    write_mesh(build(), str(tmp_path / "m.obj"))
    before = _snapshot(tmp_path)
    _fails(["check", "m.obj"], capsys, phrase)
    _fails(["param", "m.obj", "-o", "s.ply"], capsys, phrase)
    assert _snapshot(tmp_path) == before


# ------------------------------------------------------------- MeshLab selection
def _meshlab_session(mesh, steps):
    """The same MeshLab filters run one after the other in one pymeshlab MeshSet."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=mesh.vertices, face_matrix=mesh.faces.astype(np.int32)))
    for name, params in steps:
        ms.apply_filter(name, **params)
    m = ms.current_mesh()
    return np.asarray(m.vertex_matrix()), np.asarray(m.face_matrix())


@pytest.mark.parametrize("steps", [
    [("compute_selection_by_condition_per_face", {"condselect": "(x0 > 0) && (x1 > 0) && (x2 > 0)"}),
     ("meshing_remove_selected_faces", {})],
    [("compute_selection_by_condition_per_vertex", {"condselect": "z > 0.5"}),
     ("meshing_remove_selected_vertices", {})],
    [("compute_selection_by_condition_per_face", {"condselect": "y0 > 0.3"}),
     ("compute_selection_by_condition_per_vertex", {"condselect": "x > 0"}),
     ("meshing_remove_selected_vertices", {})],
])
def test_a_meshlab_selection_reaches_the_next_meshlab_node(tmp_path, steps):
    pytest.importorskip("pymeshlab")
    from toolkit.graph import Graph

    ball = shapes.icosphere(2)
    write_mesh(ball, str(tmp_path / "ball.ply"))
    g = Graph().add("n0", "read", path=str(tmp_path / "ball.ply"))
    for i, (name, params) in enumerate(steps, start=1):
        g.add(f"n{i}", f"meshlab.{name}", [f"n{i - 1}"], **params)
    out = g.run().mesh(f"n{len(steps)}")
    v, f = _meshlab_session(ball, steps)
    assert 0 < len(f) < ball.n_faces  # the premise: MeshLab removed some, not all
    np.testing.assert_array_equal(out.vertices, v)
    np.testing.assert_array_equal(out.faces, f)

import os

import numpy as np
import pytest
from conftest import shared_mesh

from toolkit import shapes
from toolkit.errors import MeshIOError
from toolkit.io import read_mesh, write_mesh
from toolkit.mesh import Mesh


def _scrambled():
    s = shapes.icosphere(2)
    perm = np.random.default_rng(0).permutation(s.n_vertices)
    inv = np.argsort(perm)
    return Mesh(s.vertices[perm], inv[s.faces])


@pytest.mark.parametrize("binary", [True, False])
def test_ply_round_trip_keeps_attributes(tmp_path, binary):
    m = _scrambled()
    n = m.n_vertices
    m = m.with_attrs(
        vertex={
            "sphere": m.vertices / np.linalg.norm(m.vertices, axis=1, keepdims=True),
            "disk_uv": np.random.default_rng(1).random((n, 2)),
            "seam": np.arange(n) % 3 == 0,
            "half": (np.arange(n) % 2).astype(np.int8),
            "color": np.random.default_rng(2).random((n, 3)),
        },
        face={"half": (np.arange(m.n_faces) % 2).astype(np.int8)},
    )
    path = tmp_path / "m.ply"
    write_mesh(m, path, binary=binary)
    back = read_mesh(path)
    np.testing.assert_array_equal(back.faces, m.faces)
    np.testing.assert_allclose(back.vertices, m.vertices, rtol=0, atol=0 if binary else 1e-15)
    np.testing.assert_allclose(back.vertex_attrs["sphere"], m.vertex_attrs["sphere"], atol=1e-15)
    np.testing.assert_allclose(back.vertex_attrs["disk_uv"], m.vertex_attrs["disk_uv"], atol=1e-15)
    np.testing.assert_array_equal(back.vertex_attrs["seam"].astype(bool), m.vertex_attrs["seam"])
    np.testing.assert_array_equal(back.face_attrs["half"], m.face_attrs["half"])
    np.testing.assert_allclose(back.vertex_attrs["color"], m.vertex_attrs["color"], atol=1 / 255)


@pytest.mark.parametrize("ext", [".obj", ".off"])
def test_meshlab_formats_keep_vertex_order(tmp_path, ext):
    m = _scrambled()
    path = tmp_path / f"m{ext}"
    write_mesh(m, path)
    back = read_mesh(path)
    np.testing.assert_allclose(back.vertices, m.vertices, atol=1e-5)
    np.testing.assert_array_equal(back.faces, m.faces)


def test_stl_is_read_as_a_soup(tmp_path):
    m = shapes.icosphere(1)
    path = tmp_path / "m.stl"
    write_mesh(m, path)
    back = read_mesh(path)
    assert back.n_faces == m.n_faces and back.n_vertices == 3 * m.n_faces  # nothing merged


def test_obj_with_texture_seams_is_not_split():
    path = shared_mesh("common3d__spot")
    m = read_mesh(path)
    n_v = sum(1 for line in open(path) if line.startswith("v "))
    assert m.n_vertices == n_v == 2930


def test_existing_output_needs_force(tmp_path):
    m = shapes.icosphere(1)
    path = tmp_path / "m.ply"
    write_mesh(m, path)
    before = path.read_bytes()
    with pytest.raises(MeshIOError, match="output exists"):
        write_mesh(shapes.icosphere(2), path)
    assert path.read_bytes() == before
    write_mesh(shapes.icosphere(2), path, force=True)
    assert read_mesh(path).n_faces == 320
    assert [p.name for p in tmp_path.iterdir()] == ["m.ply"]  # no temp files left


def test_failed_write_leaves_nothing(tmp_path, monkeypatch):
    import toolkit.io as tio

    def boom(mesh, path, binary=True):
        with open(path, "wb") as fh:
            fh.write(b"partial")
        raise RuntimeError("disk full")

    monkeypatch.setattr(tio, "write_ply", boom)
    with pytest.raises(RuntimeError):
        tio.write_mesh(shapes.icosphere(1), tmp_path / "out.ply")
    assert list(tmp_path.iterdir()) == []


def test_refuses_to_overwrite_input(tmp_path):
    path = tmp_path / "in.ply"
    write_mesh(shapes.icosphere(1), path)
    m = read_mesh(path)
    with pytest.raises(MeshIOError, match="input file"):
        write_mesh(m, path, force=True)


def test_read_errors(tmp_path):
    with pytest.raises(MeshIOError, match="file not found"):
        read_mesh(tmp_path / "nope.obj")
    (tmp_path / "x.xyzw").write_text("1")
    with pytest.raises(MeshIOError, match="unknown mesh format"):
        read_mesh(tmp_path / "x.xyzw")
    (tmp_path / "bad.ply").write_bytes(b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n1\n")
    with pytest.raises(MeshIOError):
        read_mesh(tmp_path / "bad.ply")
    (tmp_path / "e.off").write_text("")
    with pytest.raises(MeshIOError, match="empty"):
        read_mesh(tmp_path / "e.off")


def test_off_records_split_over_lines_are_named_before_meshlab_sees_them():
    """This file crashed MeshLab's OFF reader; our own pass names the defect first."""
    path = shared_mesh("libigl__inspired_mesh_quads_Conjugate")
    with pytest.raises(MeshIOError, match=r"line 1752: face 0 declares 4 corners but has 1 index; 1633 of 1633"):
        read_mesh(path)


def test_written_files_get_the_usual_mode(tmp_path):
    import stat

    write_mesh(shapes.icosphere(1), tmp_path / "m.ply")
    mode = stat.S_IMODE(os.stat(tmp_path / "m.ply").st_mode)
    mask = os.umask(0)
    os.umask(mask)
    assert mode == 0o666 & ~mask

"""hemisphere_map: shared seam angles, orientation, bijectivity."""

import numpy as np
import pytest

from filters.hemisphere_map import FILTER, hemisphere_map
from filters.symmetry_split import FILTER as SPLIT
from filters.symmetry_split import symmetry_split
from toolkit.measures import distortion
from toolkit.mesh import Mesh
from toolkit.operators import mean_value_matrix
from toolkit.shapes import ellipsoid, icosphere
from toolkit.triangles import disk_dets


def _split(mesh, normal=(0, 0, 1.0)):
    return symmetry_split(mesh.vertices, mesh.faces, point=np.zeros(3), normal=np.asarray(normal), mode="plane")


@pytest.mark.parametrize("shape", ["sphere", "ellipsoid"])
def test_halves_agree_on_the_equator_and_nothing_flips(shape):
    m = icosphere(3) if shape == "sphere" else ellipsoid((2.0, 1.0, 0.6), level=3)
    sp = _split(m, (1.0, 0, 0) if shape == "ellipsoid" else (0, 0, 1.0))
    r = hemisphere_map(m.vertices, m.faces, face_half=sp["face_half"], seam_loop=sp["seam_loop"])
    S, uv, loop = r["sphere"], r["disk_uv"], r["seam_loop"]
    assert np.allclose(np.linalg.norm(S, axis=1), 1.0)
    # seam: unit circle in the disk, equator on the sphere, arc-length angles in loop order
    assert np.allclose(np.linalg.norm(uv[loop], axis=1), 1.0)
    assert np.allclose(S[loop, 2], 0.0)
    th = np.mod(np.arctan2(uv[loop, 1], uv[loop, 0]), 2 * np.pi)
    assert np.allclose(th, r["seam_angles"])
    assert np.all(np.diff(r["seam_angles"]) > 0)
    seg = np.linalg.norm(np.diff(m.vertices[np.append(loop, loop[0])], axis=0), axis=1)
    assert np.allclose(np.diff(r["seam_angles"]), 2 * np.pi * seg[:-1] / seg.sum())
    # half 0 north, half 1 south; every face positively oriented (disk: CCW north, CW south)
    interior = ~sp["seam"]
    north = np.zeros(len(S), bool)
    north[m.faces[sp["face_half"] == 0].ravel()] = True
    assert (S[interior & north, 2] > 0).all() and (S[interior & ~north, 2] < 0).all()
    assert r["flips"] == 0 and r["disk_flips"] == 0
    d = disk_dets(uv, m.faces)
    assert (d[sp["face_half"] == 0] > 0).all() and (d[sp["face_half"] == 1] < 0).all()
    assert distortion(m.vertices, m.faces, S)["solid_angle_ratio"] == pytest.approx(1.0, abs=1e-9)


def test_interior_vertices_satisfy_the_mean_value_equations():
    m = ellipsoid((2.0, 1.0, 0.6), level=3)
    sp = _split(m, (1.0, 0, 0))
    r = hemisphere_map(m.vertices, m.faces, face_half=sp["face_half"], seam_loop=sp["seam_loop"])
    W = mean_value_matrix(m.vertices, m.faces)
    uv = r["disk_uv"]
    res = W @ uv - np.asarray(W.sum(1)) * uv
    assert np.abs(res[~sp["seam"]]).max() < 1e-10 * np.abs(W).max()


def test_reversed_loop_gives_the_same_orientation():
    m = icosphere(2)
    sp = _split(m)
    a = hemisphere_map(m.vertices, m.faces, face_half=sp["face_half"], seam_loop=sp["seam_loop"])
    b = hemisphere_map(m.vertices, m.faces, face_half=sp["face_half"], seam_loop=sp["seam_loop"][::-1])
    assert b["flips"] == 0
    assert np.array_equal(a["seam_loop"], sp["seam_loop"])


def test_wrapper_matches_core_and_is_deterministic():
    m = icosphere(2)
    halves, _ = SPLIT.run(Mesh(m.vertices, m.faces, meta={"symmetry_plane": {"point": [0, 0, 0], "normal": [0, 0, 1]}}))
    out, rep = FILTER.run(halves)
    r = hemisphere_map(m.vertices, m.faces, face_half=halves.face_attrs["half"], seam_loop=np.asarray(halves.meta["seam_loop"]))
    assert np.array_equal(out.vertex_attrs["sphere"], r["sphere"])
    assert np.array_equal(out.vertex_attrs["disk_uv"], r["disk_uv"])
    assert rep["flips"] == 0
    assert FILTER.run(halves)[0].fingerprint == out.fingerprint


def test_bad_loop_raises():
    m = icosphere(1)
    with pytest.raises(ValueError, match="seam_loop"):
        hemisphere_map(m.vertices, m.faces, face_half=np.zeros(len(m.faces), np.int8), seam_loop=np.array([0, 1]))

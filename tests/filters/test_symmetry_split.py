"""symmetry_split: one simple seam loop along mesh edges, two disks."""

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from filters.symmetry_split import FILTER, symmetry_split
from toolkit.errors import MeshValidationError
from toolkit.mesh import Mesh
from toolkit.shapes import ellipsoid, icosphere, open_disc, torus
from toolkit.topology import order_loop


def check_split(V, F, r):
    half_f, seam, loop = r["face_half"], r["seam"], r["seam_loop"]
    assert set(np.unique(half_f)) == {0, 1}
    # the loop is simple and closed along mesh edges
    assert len(np.unique(loop)) == len(loop) >= 3
    edges = {tuple(sorted(e)) for f in F for e in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0]))}
    for a, b in zip(loop, np.roll(loop, -1)):
        assert (min(a, b), max(a, b)) in edges
    # seam vertices are exactly those touching both halves
    touch0 = np.zeros(len(V), bool)
    touch1 = np.zeros(len(V), bool)
    touch0[F[half_f == 0].ravel()] = True
    touch1[F[half_f == 1].ravel()] = True
    assert np.array_equal(seam, touch0 & touch1)
    assert np.array_equal(np.flatnonzero(seam), np.sort(loop))
    # each half is a disk: χ = V - E + F = 1, and connected
    for s in (0, 1):
        fs = F[half_f == s]
        e = np.unique(np.sort(np.concatenate([fs[:, [0, 1]], fs[:, [1, 2]], fs[:, [2, 0]]]), axis=1), axis=0)
        assert np.unique(fs).size - len(e) + len(fs) == 1
        # faces sharing an edge
        key = np.sort(np.concatenate([fs[:, [0, 1]], fs[:, [1, 2]], fs[:, [2, 0]]]), axis=1)
        _, inv = np.unique(key, axis=0, return_inverse=True)
        fid = np.tile(np.arange(len(fs)), 3)
        A = sp.csr_matrix((np.ones(len(fid)), (fid, inv.ravel())))
        assert connected_components(A @ A.T, directed=False)[0] == 1
    # no ears: no face has all three corners on the seam
    assert not seam[F].all(axis=1).any()
    # vertex halves: seam 0, others the half of their faces
    vh = r["vertex_half"]
    assert (vh[seam] == 0).all()
    assert (vh[touch1 & ~seam] == 1).all() and (vh[touch0 & ~seam] == 0).all()


def test_icosphere_split_by_equator_plane_gives_one_loop():
    s = icosphere(3)
    r = symmetry_split(s.vertices, s.faces, point=np.zeros(3), normal=np.array([0, 0, 1.0]), mode="plane")
    check_split(s.vertices, s.faces, r)
    assert r["mode_used"] == "plane"
    assert abs(r["area_balance"] - 0.5) < 0.05
    # the seam stays close to the plane and its length close to the great circle 2π
    assert np.abs(s.vertices[r["seam_loop"], 2]).max() < 0.2
    assert r["seam_length"] == pytest.approx(2 * np.pi, rel=0.15)
    # the north half is the +z side
    c = s.vertices[s.faces].mean(axis=1)
    assert (c[r["face_half"] == 0, 2] > -0.2).all()


@pytest.mark.parametrize("mode", ["voronoi", "auto"])
def test_other_modes_give_valid_disks(mode):
    e = ellipsoid((2.0, 1.0, 0.6), level=3)
    r = symmetry_split(e.vertices, e.faces, point=np.zeros(3), normal=np.array([1.0, 0, 0]), mode=mode)
    check_split(e.vertices, e.faces, r)


def test_plane_with_two_loops_is_repaired_or_replaced_by_voronoi():
    # a banana cut by a horizontal plane near its tips: the raw plane seam has two loops
    e = ellipsoid((3.0, 0.5, 0.5), level=3)
    V = e.vertices.copy()
    V[:, 2] += V[:, 0] ** 2 / 3
    point, normal = np.array([0, 0, 1.5]), np.array([0, 0, 1.0])
    raw = np.where(((V - point) @ normal)[e.faces].sum(1) > 0, 0, 1).astype(np.int8)
    assert len(order_loop(e.faces, raw)) == 2
    plane = symmetry_split(V, e.faces, point=point, normal=normal, mode="plane")
    check_split(V, e.faces, plane)  # repaired: one tip handed to the other side
    assert plane["mode_used"] == "plane" and plane["repair_rounds"] > 0
    auto = symmetry_split(V, e.faces, point=point, normal=normal, mode="auto")
    check_split(V, e.faces, auto)
    assert auto["mode_used"] == "voronoi" and "2 loops" in auto["attempts"][0]


def test_deterministic_and_wrapper_matches_core():
    e = ellipsoid((2.0, 1.0, 0.6), level=2)
    mesh = Mesh(e.vertices, e.faces, meta={"symmetry_plane": {"point": [0, 0, 0], "normal": [0, 0, 1]}})
    out, rep = FILTER.run(mesh)
    r = symmetry_split(e.vertices, e.faces, point=np.zeros(3), normal=np.array([0, 0, 1.0]))
    assert np.array_equal(out.face_attrs["half"], r["face_half"])
    assert np.array_equal(out.vertex_attrs["seam"], r["seam"])
    assert out.meta["seam_loop"] == [int(x) for x in r["seam_loop"]]
    assert rep["seam_vertices"] == len(r["seam_loop"])
    out2, _ = FILTER.run(mesh)
    assert out2.fingerprint == out.fingerprint


@pytest.mark.parametrize("bad", [torus, open_disc])
def test_non_genus0_input_is_rejected(bad):
    with pytest.raises(MeshValidationError):
        FILTER.run(bad())


def test_bad_mode_raises():
    s = icosphere(1)
    with pytest.raises(ValueError, match="mode"):
        symmetry_split(s.vertices, s.faces, mode="diagonal")

"""spherical_parameterize on the smallest closed genus-0 meshes.

The tetrahedron has no seam that splits it into two disks; it and the other meshes the
symmetry path cannot split are mapped by a checked central projection instead, while the
meshes the symmetry path handles keep it.
"""

import json

import numpy as np
import pytest

from filters.spherical_parameterize import FILTER, TINY_FACES, spherical_parameterize
from filters.symmetry_split import NoDiskSplitError, symmetry_split
from toolkit import shapes
from toolkit.app.cli import main
from toolkit.errors import PreconditionError
from toolkit.io import read_mesh, write_mesh
from toolkit.mesh import Mesh

TET = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float)
TET_F = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
OCTA = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
OCTA_F = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
BIPYRAMID_F = np.array([[0, 1, 3], [1, 2, 3], [2, 0, 3], [1, 0, 4], [2, 1, 4], [0, 2, 4]])
# the tetrahedron with face (0, 1, 2) replaced by a fan around vertex 4 = (s, s, -s): s < 1/3 dents
# it in (non-convex; still a triangular bipyramid combinatorially)
DENTED_F = np.array([[3, 0, 2], [3, 2, 1], [3, 1, 0], [1, 2, 4], [2, 0, 4], [0, 1, 4]])


def dented_tetrahedron(s):
    return np.vstack([TET, [s, s, -s]]), DENTED_F


def bipyramid():
    t = 2 * np.pi * np.arange(3) / 3
    return np.vstack([np.c_[np.cos(t), np.sin(t), np.zeros(3)], [[0, 0, 1], [0, 0, -1]]]), BIPYRAMID_F


# (name, mesh, path taken)
CASES = [
    ("tetrahedron", (TET, TET_F), "central_projection"),
    ("cube", (shapes.cube().vertices, shapes.cube().faces), "symmetry"),
    ("octahedron", (OCTA, OCTA_F), "symmetry"),
    ("bipyramid", bipyramid(), "symmetry"),
    (
        "irregular bipyramid",
        (np.array([[-0.5, -2.5, 0.0], [-2.2, 0.5, -1.0], [1.0, 2.1, -0.6], [0.3, 0.2, -1.8], [-0.7, 0.0, 0.7]]), BIPYRAMID_F),
        "central_projection",
    ),
    ("dented tetrahedron", dented_tetrahedron(0.1), "central_projection"),
    ("dented past its centroid", dented_tetrahedron(-0.2), "central_projection"),
    # self-intersecting: no point sees every face from inside
    (
        "folded bipyramid",
        (np.array([[1.6, 0.6, 0.5], [-0.8, 1.5, 1.3], [-0.5, 0.0, -1.0], [1.5, 0.4, -0.1], [0.4, 0.4, -0.4]]), BIPYRAMID_F),
        "convex_realization",
    ),
]


def translated_orientation(S, F):
    """((b - a) × (c - a)) · (a + b + c) per face: positive when the face keeps its orientation."""
    a, b, c = S[F[:, 0]], S[F[:, 1]], S[F[:, 2]]
    return np.einsum("ij,ij->i", np.cross(b - a, c - a), a + b + c)


@pytest.mark.parametrize("name, mesh, path", CASES, ids=[c[0] for c in CASES])
def test_tiny_meshes_map_without_flips(name, mesh, path):
    V, F = (np.asarray(x) for x in mesh)
    S, rep = spherical_parameterize(V, F)
    assert rep["path"] == path
    assert S.shape == V.shape
    assert (translated_orientation(S, F) > 0).all()
    np.testing.assert_allclose(np.linalg.norm(S, axis=1), 1.0, atol=1e-12)
    assert rep["final"]["flips"] == 0 and rep["final"]["solid_angle_ratio"] == pytest.approx(1.0, abs=1e-9)
    if path == "symmetry":
        assert rep["split"] is not None and not any("central projection" in n for n in rep["notes"])
    else:
        assert rep["plane"] is None and rep["split"] is None and rep["refine"] is None
        assert len(rep["notes"]) == 1 and "mapped by central projection" in rep["notes"][0]
        assert not rep["halves"]["seam"].any() and len(rep["halves"]["seam_loop"]) == 0


def test_the_tetrahedron_has_no_two_disk_split():
    with pytest.raises(NoDiskSplitError, match="spherical_parameterize maps those without a seam"):
        symmetry_split(TET, TET_F)


def test_central_projection_keeps_vertex_order():
    # without the Möbius step and the final rotation the map is the radial projection from the
    # centroid, vertex by vertex
    perm = np.array([2, 0, 3, 1])
    inverse = np.argsort(perm)
    for V, F in ((TET, TET_F), (TET[perm], inverse[TET_F])):
        S, rep = spherical_parameterize(V, F, mobius=False, orient="none")
        d = V - V.mean(axis=0)
        np.testing.assert_allclose(S, d / np.linalg.norm(d, axis=1, keepdims=True), atol=1e-15)
        assert rep["mobius"] is None and set(rep["stages"]) == {"central_projection"}
    S1, _ = spherical_parameterize(TET, TET_F)
    S2, _ = spherical_parameterize(TET[perm], inverse[TET_F])
    np.testing.assert_allclose(S2, S1[perm], atol=1e-12)


def test_the_kernel_centre_serves_when_the_centroid_does_not():
    V, F = dented_tetrahedron(-0.2)
    S, rep = spherical_parameterize(V, F)
    assert "from the kernel centre" in rep["notes"][0]
    assert set(rep["stages"]) == {"central_projection", "mobius"}
    assert rep["seconds"]["total"] >= sum(v for k, v in rep["seconds"].items() if k != "total") * 0.99


def test_a_failed_symmetry_path_falls_back_only_on_tiny_meshes(monkeypatch):
    import filters.spherical_parameterize as module

    def no_split(*args, **kwargs):
        raise NoDiskSplitError("symmetry_split: no split into two disks found")

    monkeypatch.setattr(module, "symmetry_split", no_split)
    small, large = shapes.icosphere(1), shapes.icosphere(2)
    assert len(small.faces) <= TINY_FACES < len(large.faces)
    S, rep = spherical_parameterize(small.vertices, small.faces)
    assert rep["path"] == "central_projection" and rep["final"]["flips"] == 0
    with pytest.raises(NoDiskSplitError):
        spherical_parameterize(large.vertices, large.faces)


def test_a_flipped_symmetry_map_falls_back_on_a_tiny_mesh(monkeypatch):
    import filters.spherical_parameterize as module

    def flipped(*args, **kwargs):
        raise module._FlippedMap("spherical_parameterize: 1 flipped faces in the final map")

    monkeypatch.setattr(module, "_symmetry_path", flipped)
    S, rep = spherical_parameterize(OCTA, OCTA_F)
    assert rep["path"] == "central_projection" and "has flipped faces" in rep["notes"][0]
    assert (translated_orientation(S, OCTA_F) > 0).all()


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")  # the split meets the unused vertex
def test_a_vertex_no_face_places_is_a_one_line_error():
    # an unused vertex at the centroid has no place on the sphere: refused before any path runs
    V = np.vstack([TET, TET.mean(axis=0)])
    with pytest.raises(PreconditionError, match="1 of 5 vertices belong to no face \\(first 4\\)") as err:
        spherical_parameterize(V, TET_F)
    assert "\n" not in str(err.value)


def test_the_filter_reports_the_path_and_no_seam():
    out, rep = FILTER.run(Mesh(TET, TET_F))
    assert rep["path"] == "central_projection"
    assert not out.vertex_attrs["seam"].any() and out.meta["seam_loop"] == []
    assert (translated_orientation(out.vertex_attrs["sphere"], TET_F) > 0).all()


def test_the_cli_maps_a_tetrahedron(tmp_path, capsys):
    write_mesh(Mesh(TET, TET_F), tmp_path / "tet.obj")
    out, report = tmp_path / "tet_sphere.ply", tmp_path / "tet.json"
    assert main(["param", str(tmp_path / "tet.obj"), "-o", str(out), "--report", str(report)]) == 0
    assert "central projection" in capsys.readouterr().err
    s = read_mesh(out)
    np.testing.assert_array_equal(s.faces, TET_F)
    np.testing.assert_allclose(s.vertex_attrs["surface"], TET, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(s.vertices, axis=1), 1.0, atol=1e-6)
    assert (translated_orientation(s.vertices, s.faces) > 0).all()
    assert json.loads(report.read_text())["path"] == "central_projection"

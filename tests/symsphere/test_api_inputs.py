"""symsphere.parameterize from every mesh kind: vertex order kept, zero flips, results in the input's kind."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import symsphere
from toolkit.errors import MeshValidationError, ParamError
from toolkit.io import read_mesh
from toolkit.mesh import Mesh
from toolkit.shapes import icosphere, torus

REPO = Path(__file__).resolve().parents[2]
SPOT = str(REPO / "examples" / "spot.obj")


def _orientation(sphere, faces):
    """((b - a) x (c - a)) . (a + b + c) per face: positive for a chord triangle facing outward."""
    s = np.asarray(sphere, np.float64)
    a, b, c = s[faces[:, 0]], s[faces[:, 1]], s[faces[:, 2]]
    return np.einsum("ij,ij->i", np.cross(b - a, c - a), a + b + c)


@pytest.fixture(scope="module")
def spot():
    m = read_mesh(SPOT)
    return np.array(m.vertices), np.array(m.faces)


@pytest.fixture(scope="module")
def reference(spot):
    """The map of the file itself, as `symsphere param` computes it."""
    return symsphere.parameterize(SPOT)


def _o3d():
    from toolkit.open3d_support import o3d

    return o3d()


def _as_kind(kind, V, F):
    if kind == "arrays":
        return V, F
    if kind == "trimesh":
        trimesh = pytest.importorskip("trimesh")
        return trimesh.load(SPOT, process=False, maintain_order=True)
    if kind == "open3d":
        o = _o3d()
        return o.geometry.TriangleMesh(o.utility.Vector3dVector(V), o.utility.Vector3iVector(F.astype(np.int32)))
    if kind == "open3d.t":
        o = _o3d()
        return o.t.geometry.TriangleMesh(o.core.Tensor(V), o.core.Tensor(F))
    import pymeshlab

    m = pymeshlab.Mesh(vertex_matrix=V, face_matrix=F.astype(np.int32))
    if kind == "pymeshlab":
        return m
    ms = pymeshlab.MeshSet()
    ms.add_mesh(m, "spot")
    return ms


def _faces_of(result, kind):
    """(V, F) of a result of each kind, read with that kind's own API."""
    if kind == "arrays":
        return result
    if kind == "trimesh":
        return np.asarray(result.vertices), np.asarray(result.faces)
    if kind == "open3d":
        return np.asarray(result.vertices), np.asarray(result.triangles)
    if kind == "open3d.t":
        return result.vertex.positions.numpy(), result.triangle.indices.numpy()
    m = result if kind == "pymeshlab" else result.current_mesh()
    return m.vertex_matrix(), m.face_matrix()


KINDS = {
    "arrays": "tuple",
    "trimesh": "Trimesh",
    "open3d": "TriangleMesh",
    "open3d.t": "TriangleMesh",
    "pymeshlab": "Mesh",
    "pymeshlab.MeshSet": "MeshSet",
}


@pytest.mark.parametrize("kind", list(KINDS))
def test_every_kind_maps_in_its_vertex_order_without_flips(kind, spot, reference):
    V, F = spot
    s = symsphere.parameterize(_as_kind(kind, V, F))
    assert np.array_equal(s.mesh.vertices, V) and np.array_equal(s.faces, F)  # vertex i is the input's vertex i
    assert np.array_equal(s.sphere, reference.sphere)  # the same map as the file's, bit for bit
    assert s.measures["flips"] == 0
    assert (_orientation(s.sphere, F) > 0).all()
    assert np.allclose(np.linalg.norm(s.sphere, axis=1), 1.0)
    r = s.remesh(level=4)
    assert type(r).__name__ == KINDS[kind]
    rv, rf = _faces_of(r, kind)
    assert rf.shape == (5120, 3) and rv.shape == (2562, 3)
    assert symsphere.check((rv, rf))["ok"]  # closed, manifold, genus 0, outward


def test_the_issue_one_liner_prints_trimesh_5120_0():
    pytest.importorskip("trimesh")
    code = (
        "import symsphere, trimesh; m = trimesh.load('examples/spot.obj', process=False, maintain_order=True); "
        "s = symsphere.parameterize(m); r = s.remesh(level=4); "
        "print(type(r).__name__, r.faces.shape, s.measures['flips'])"
    )
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "Trimesh (5120, 3) 0"


def test_a_remesh_of_a_trimesh_carries_its_sphere(spot, reference):
    trimesh = pytest.importorskip("trimesh")
    s = symsphere.parameterize(trimesh.load(SPOT, process=False, maintain_order=True))
    r = s.remesh(level=2)
    sphere = np.asarray(r.vertex_attributes["sphere"])
    assert sphere.shape == (162, 3) and (_orientation(sphere, np.asarray(r.faces)) > 0).all()
    on_sphere = s.sphere_mesh()  # the sphere as a trimesh, the surface positions carried along
    assert isinstance(on_sphere, trimesh.Trimesh) and np.array_equal(on_sphere.vertices, s.sphere)
    assert np.array_equal(on_sphere.vertex_attributes["surface"], spot[0])


def test_default_trimesh_processing_is_an_open_boundary_error():
    trimesh = pytest.importorskip("trimesh")
    split = trimesh.load(SPOT)  # default processing splits the UV seams
    with pytest.raises(MeshValidationError) as err:
        symsphere.parameterize(split)
    text = str(err.value)
    assert "\n" not in text and "not closed:" in text and "boundary edges" in text
    assert "process=False, maintain_order=True" in text


def test_a_mesh_carrying_its_sphere_is_used_as_given(reference):
    r = symsphere.remesh(reference.mesh, level=3)
    assert isinstance(r, Mesh) and r.n_faces == 1280


def test_a_sphere_array_is_the_sphere_file_of_the_cli(spot, reference, tmp_path):
    # `--sphere S.ply` and the same positions as an array go through the same check (renormalised alike)
    V, F = spot
    reference.save(tmp_path / "s.ply")
    rv, rf = symsphere.remesh((V, F), level=2, sphere=np.array(reference.sphere))
    expected = symsphere.remesh(SPOT, level=2, sphere=tmp_path / "s.ply")
    assert np.array_equal(rv, expected.vertices) and np.array_equal(rf, expected.faces)
    assert np.allclose(rv, symsphere.remesh(reference, level=2).vertices, atol=1e-12)


def test_errors_are_the_cli_lines():
    t = torus()
    with pytest.raises(MeshValidationError, match=r"^mesh: input 'mesh': not genus 0: genus 1") as err:
        symsphere.parameterize((t.vertices, t.faces))
    assert "\n" not in str(err.value)
    with pytest.raises(MeshValidationError, match=r"^mesh: vertices must have shape \(n, 3\), got \(4, 2\)"):
        symsphere.parameterize((np.zeros((4, 2)), [[0, 1, 2]]))
    with pytest.raises(MeshValidationError, match=r"^mesh: faces index vertices out of range"):
        symsphere.parameterize((np.zeros((3, 3)), [[0, 1, 5]]))
    with pytest.raises(MeshValidationError, match="integer vertex indices"):
        symsphere.parameterize((np.zeros((3, 3)), [[0, 1, 1.5]]))
    with pytest.raises(ParamError, match=r"^param: balance"):
        symsphere.parameterize(icosphere(1), balance=2.0)
    with pytest.raises(ParamError, match="not both"):
        symsphere.remesh(icosphere(1), level=1, error="1%")
    with pytest.raises(TypeError, match="not a mesh symsphere reads"):
        symsphere.parameterize(42)
    from toolkit.errors import MeshIOError

    with pytest.raises(MeshIOError, match=r"nope\.obj: file not found"):
        symsphere.parameterize("nope.obj")


def test_a_sphere_from_another_mesh_is_refused(reference):
    other = icosphere(2)
    with pytest.raises(MeshValidationError, match=r"^sphere: positions of shape \(162, 3\), but the mesh has 2930 vertices"):
        symsphere.remesh(SPOT, level=1, sphere=np.array(other.vertices))

"""The progressive mesh: every level a closed genus-0 manifold, undone exactly; re-insertion injective."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import squeezed_cap_mesh

from toolkit import shapes
from toolkit.hierarchy import MAX_TURN_COS, build_hierarchy, compact, insert_vertices
from toolkit.io import read_mesh
from toolkit.mover import repair_flips
from toolkit.topology import vertex_adjacency
from toolkit.triangles import sphere_dets


def _closed_genus0(faces: np.ndarray, n_alive: int) -> None:
    """Every directed edge once with its reverse present, no repeated face, degrees >= 3, χ = 2."""
    a, b = faces.ravel(), np.roll(faces, -1, axis=1).ravel()
    key = a * (faces.max() + 1) + b
    rkey = b * (faces.max() + 1) + a
    assert len(np.unique(key)) == len(key), "a directed edge is used twice"
    assert np.isin(rkey, key).all(), "an edge has one face"
    assert (faces[:, 0] != faces[:, 1]).all() and (faces[:, 1] != faces[:, 2]).all() and (faces[:, 0] != faces[:, 2]).all()
    assert len(np.unique(np.sort(faces, axis=1), axis=0)) == len(faces)
    used = np.unique(faces)
    assert len(used) == n_alive
    A = vertex_adjacency(faces, faces.max() + 1)
    assert (np.diff(A.indptr)[used] >= 3).all()
    assert n_alive - len(key) // 2 + len(faces) == 2


@pytest.fixture(scope="module")
def spot():
    m = read_mesh("examples/spot.obj")
    return np.asarray(m.vertices), np.asarray(m.faces)


def test_every_level_is_a_closed_genus0_manifold_and_undo_restores_the_input(spot):
    V, F = spot
    h = build_hierarchy(V, F, coarse_faces=300)
    assert len(h.levels) > 5 and len(h.coarse_faces) <= 0.2 * len(F)
    faces = h.coarse_faces
    for d in range(len(h.levels), -1, -1):
        alive = h.active(d)
        # every face of the level holds alive vertices only, and the vertex ids are the input's
        assert alive[faces].all()
        local, ids = compact(faces, alive)
        assert np.array_equal(ids[local], faces)
        _closed_genus0(faces, int(alive.sum()))
        if d:
            level = h.levels[d - 1]
            # the removed vertices are alive one level finer, never adjacent there, and their targets stay
            assert h.active(d - 1)[level.removed].all() and alive[level.target].all()
            faces = level.undo(faces)
            A = vertex_adjacency(faces, len(V))
            assert A[level.removed][:, level.removed].nnz == 0
    assert np.array_equal(faces, F)


def test_removed_vertices_are_dropped_once_and_coarse_vertices_are_a_subset(spot):
    V, F = spot
    h = build_hierarchy(V, F, coarse_faces=300)
    removed = np.concatenate([lv.removed for lv in h.levels])
    assert len(np.unique(removed)) == len(removed)
    assert len(removed) + len(np.unique(h.coarse_faces)) == len(V)
    assert not np.isin(removed, h.coarse_faces).any()


def test_each_collapse_turns_no_face_normal_past_the_bound():
    ico = shapes.icosphere(4)
    V = ico.vertices * np.array([3.0, 1.0, 0.5])
    h = build_hierarchy(V, ico.faces, coarse_faces=200)
    coarse = h.coarse_faces
    for level in reversed(h.levels):
        fine = level.undo(coarse)
        keep = np.ones(len(fine), bool)
        keep[level.deleted] = False
        before, after = fine[keep], coarse
        moved = (before != after).any(axis=1)
        assert moved.any()

        def normals(f):
            return np.cross(V[f[:, 1]] - V[f[:, 0]], V[f[:, 2]] - V[f[:, 0]])

        n0, n1 = normals(before[moved]), normals(after[moved])
        cos = np.einsum("ij,ij->i", n0, n1) / (np.linalg.norm(n0, axis=1) * np.linalg.norm(n1, axis=1))
        assert (cos > MAX_TURN_COS).all()
        coarse = fine


@pytest.mark.parametrize("squeeze", [1.0, 1024.0])
def test_reinsertion_is_injective_at_every_level_on_a_squeezed_map(squeeze):
    m = squeezed_cap_mesh(level=5, cap=0.5, squeeze=squeeze)
    V, F, S = m.vertices, m.faces, m.vertex_attrs["sphere"]
    h = build_hierarchy(V, F, coarse_faces=100)
    # the analytic map restricted to the coarse vertices need not be injective (linear
    # interpolation of a map is not): a flip-free coarse start first
    X, left = repair_flips(S, h.coarse_faces, max_rounds=200)
    assert left == 0
    faces = h.coarse_faces
    for d in range(len(h.levels), 0, -1):
        level = h.levels[d - 1]
        faces = level.undo(faces)
        failed = insert_vertices(X, faces, level)
        assert failed.size == 0
        assert (sphere_dets(X, faces) > 0).all(), f"a face flipped at level {d - 1}"
        assert np.allclose(np.linalg.norm(X[level.removed], axis=1), 1.0)

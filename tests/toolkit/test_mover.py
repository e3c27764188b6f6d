"""toolkit.mover: kernel-restricted moves never flip a face; the repair untangles a folded fan."""

import numpy as np

from toolkit.mover import KernelMover, repair_flips, ring_average
from toolkit.shapes import icosphere
from toolkit.topology import vertex_adjacency
from toolkit.triangles import flipped_faces


def test_kernel_mover_refuses_a_flipping_target():
    s = icosphere(2)
    S = s.vertices.copy()
    mover = KernelMover(s.faces, len(S))
    v = np.array([0])
    # target: the antipode (every incident face would flip)
    moved = mover.move(S, v, -S[v], policy="largest")
    assert len(moved) == 0 or not flipped_faces(S, s.faces).any()
    assert not flipped_faces(S, s.faces).any()


def test_ring_average_of_a_round_sphere_is_almost_the_vertex():
    s = icosphere(3)
    A = vertex_adjacency(s.faces, s.n_vertices)
    rows = np.arange(0, s.n_vertices, 7)
    avg = ring_average(A, s.vertices, rows)
    np.testing.assert_allclose(np.linalg.norm(avg, axis=1), 1.0)
    assert (np.einsum("ij,ij->i", avg, s.vertices[rows]) > 0.99).all()


def test_repair_flips_untangles_a_pushed_vertex_and_patience_gives_up_on_a_frozen_one():
    s = icosphere(3)
    S = np.array(s.vertices)
    v = int(s.faces[0, 0])
    nb = s.faces[(s.faces == v).any(axis=1)].ravel()
    far = int(nb[nb != v][0])
    S[v] = S[far] + 1.5 * (S[far] - S[v])  # push v past a neighbour: its fan folds over
    S[v] /= np.linalg.norm(S[v])
    bad = int(flipped_faces(S, s.faces).sum())
    assert bad > 0
    fixed, left = repair_flips(S, s.faces, patience=8)
    assert left == 0 and not flipped_faces(fixed, s.faces).any()
    frozen = np.ones(len(S), bool)  # nothing may move: the repair stalls at once
    out, left = repair_flips(S, s.faces, fixed=frozen, patience=2)
    assert left == bad and np.array_equal(out, S)

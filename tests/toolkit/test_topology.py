"""toolkit.topology: twins, adjacency, incidence, rings, loops and independent sets on analytic meshes."""

import numpy as np

from toolkit.shapes import icosphere, open_disc
from toolkit.topology import (
    boundary_edge_mask,
    half_edge_twins,
    half_edges,
    independent_sets,
    order_loop,
    ring_distance,
    vertex_adjacency,
    vertex_corner_csr,
)


def test_twins_of_a_closed_mesh_pair_every_half_edge():
    s = icosphere(2)
    he = half_edges(s.faces)
    tw = half_edge_twins(s.faces)
    assert (tw >= 0).all()
    assert np.array_equal(tw[tw], np.arange(len(tw)))  # an involution
    assert np.array_equal(he[tw], he[:, ::-1])  # running the other way
    assert np.array_equal(he, s.half_edges)


def test_twins_of_a_repeated_directed_edge_are_the_first_reverse_half_edge():
    # a directed edge used by two faces (non-manifold, inconsistently oriented): every
    # half-edge's twin is the lowest-numbered half-edge running the other way
    s = icosphere(1)
    F = np.vstack([s.faces, s.faces[:3], [[s.faces[0, 1], s.faces[0, 0], s.n_vertices]]])
    he = half_edges(F)
    first = {}
    for k, (a, b) in enumerate(he.tolist()):
        first.setdefault((a, b), k)
    expected = [first.get((b, a), -1) for a, b in he.tolist()]
    np.testing.assert_array_equal(half_edge_twins(F), expected)
    assert (half_edge_twins(F) == -1).sum() == 2  # the new face's two edges to the new vertex


def test_open_disc_has_one_boundary_loop_counter_clockwise():
    d = open_disc(rings=3, sectors=8)
    tw = half_edge_twins(d.faces)
    loops = order_loop(d.faces, np.zeros(len(d.faces), np.int8), tw)
    assert len(loops) == 1
    loop = loops[0]
    assert len(loop) == (tw < 0).sum()
    p = d.vertices[loop, :2]
    signed = 0.5 * np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
    assert signed > 0  # the disc (normal +z) is on the loop's left


def test_boundary_edges_of_a_split_sphere_form_the_seam():
    s = icosphere(2)
    side = (s.vertices[s.faces].mean(axis=1)[:, 2] < 0).astype(np.int8)
    mask = boundary_edge_mask(s.faces, side)
    loops = order_loop(s.faces, side)
    assert len(loops) == 1 and 2 * len(loops[0]) == mask.sum()  # both half-edges of each seam edge


def test_adjacency_incidence_and_rings_of_an_icosahedron():
    s = icosphere(0)
    A = vertex_adjacency(s.faces, s.n_vertices)
    assert (A != A.T).nnz == 0 and A.diagonal().sum() == 0
    assert (np.asarray(A.sum(axis=1)).ravel() == 5).all()
    indptr, corners = vertex_corner_csr(s.faces, s.n_vertices)
    assert (np.diff(indptr) == 5).all()
    for v in range(s.n_vertices):
        at = corners[indptr[v] : indptr[v + 1]]
        assert (s.faces.ravel()[at] == v).all() and (np.diff(at) > 0).all()
    seeds = np.zeros(s.n_vertices, bool)
    seeds[0] = True
    d = ring_distance(A, seeds, 1)
    assert (d == 0).sum() == 1 and (d == 1).sum() == 5 and (d == 2).sum() == 6
    assert np.bincount(ring_distance(A, seeds, 3)).tolist() == [1, 5, 5, 1]  # the antipode is 3 rings away


def test_independent_sets_partition_the_candidates_without_neighbours():
    s = icosphere(3)
    A = vertex_adjacency(s.faces, s.n_vertices).tocoo()
    cand = s.vertices[:, 0] > -0.3
    sets = independent_sets(A.tocsr(), cand, seed=1)
    allv = np.concatenate(sets)
    assert np.array_equal(np.sort(allv), np.flatnonzero(cand))
    label = np.full(s.n_vertices, -1)
    for k, ids in enumerate(sets):
        label[ids] = k
    same = (label[A.row] == label[A.col]) & (label[A.row] >= 0)
    assert not same.any()
    assert [x.tolist() for x in independent_sets(A.tocsr(), cand, seed=1)] == [x.tolist() for x in sets]

"""Seamless sphere maps: star-shaped centres, checked central projection, convex realization."""

import numpy as np
import pytest

from toolkit import shapes
from toolkit.central_projection import central_projection, convex_realization, star_center
from toolkit.triangles import flipped_faces

TET = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float)
TET_F = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
DENTED_F = np.array([[3, 0, 2], [3, 2, 1], [3, 1, 0], [1, 2, 4], [2, 0, 4], [0, 1, 4]])


def c_prism():
    """A 'C'-shaped polygon extruded: closed genus 0, and no point sees all of it."""
    poly = np.array([[0, 0], [3, 0], [3, 1], [1, 1], [1, 2], [3, 2], [3, 3], [0, 3]], float)
    n = len(poly)
    V = np.vstack([np.c_[poly, np.zeros(n)], np.c_[poly, np.ones(n)]])
    F = []
    for a, b, c in [(0, 1, 2), (0, 2, 3), (0, 3, 4), (0, 4, 7), (4, 5, 6), (4, 6, 7)]:
        F += [(a, c, b), (a + n, b + n, c + n)]
    for i in range(n):
        j = (i + 1) % n
        F += [(i, j, j + n), (i, j + n, i + n)]
    return V, np.array(F)


def stacked(rng, inserts):
    """A tetrahedron whose faces are repeatedly split at their centroid (many degree-3 vertices)."""
    V, F = list(TET), [tuple(f) for f in TET_F]
    for _ in range(inserts):
        a, b, c = F.pop(int(rng.integers(len(F))))
        V.append((V[a] + V[b] + V[c]) / 3)
        d = len(V) - 1
        F += [(a, b, d), (b, c, d), (c, a, d)]
    return np.array(V), np.array(F)


def cone_volumes(V, F, p):
    a, b, c = (V[F[:, k]] - p for k in range(3))
    return np.einsum("ij,ij->i", a, np.cross(b, c))


def test_star_center_prefers_the_vertex_centroid():
    center, kind = star_center(TET, TET_F)
    assert kind == "vertex centroid" and np.allclose(center, 0)


def test_star_center_finds_the_kernel_when_the_centroid_is_outside_it():
    V = np.vstack([TET, [-0.2, -0.2, 0.2]])  # face (0, 1, 2) dented in past the centroid
    assert not (cone_volumes(V, DENTED_F, V.mean(axis=0)) > 0).all()
    center, kind = star_center(V, DENTED_F)
    assert kind == "kernel centre" and (cone_volumes(V, DENTED_F, center) > 0).all()


def test_star_center_is_none_without_a_kernel():
    assert star_center(*c_prism()) is None


def test_central_projection_is_checked_not_assumed():
    S = central_projection(TET, TET_F, np.zeros(3))
    assert S is not None and not flipped_faces(S, TET_F).any()
    np.testing.assert_allclose(S, TET / np.sqrt(3), atol=1e-15)
    assert central_projection(TET, TET_F, np.array([2.0, 0, 0])) is None  # outside: faces flip
    assert central_projection(TET, TET_F, TET[0]) is None  # a vertex at the centre has no direction


@pytest.mark.parametrize("name", ["tetrahedron", "icosphere", "c_prism", "stacked"])
def test_convex_realization_is_convex_with_the_same_faces(name):
    V, F = {
        "tetrahedron": lambda: (TET, TET_F),
        "icosphere": lambda: (shapes.icosphere(2).vertices, shapes.icosphere(2).faces),
        "c_prism": c_prism,
        "stacked": lambda: stacked(np.random.default_rng(3), 40),
    }[name]()
    P = convex_realization(F, len(V))
    assert P.shape == (len(V), 3)
    # convex, faces outward: every vertex lies on or behind every face's plane
    a, b, c = (P[F[:, k]] for k in range(3))
    n = np.cross(b - a, c - a)
    height = np.einsum("fj,fvj->fv", n, P[None] - a[:, None])
    assert (height <= 1e-9 * np.abs(height).max()).all()
    S = central_projection(P, F, P.mean(axis=0))
    assert S is not None and not flipped_faces(S, F).any()


def test_convex_realization_refuses_what_no_polyhedron_has():
    with pytest.raises(ValueError, match="1 unused"):
        convex_realization(TET_F, 5)
    with pytest.raises(ValueError, match="not closed"):
        convex_realization(TET_F[:3], 4)

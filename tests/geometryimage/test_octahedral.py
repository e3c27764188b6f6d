"""Octahedral layout: round trips, equal-area property, fold symmetry, grid conventions."""

import numpy as np
import pytest

from geometryimage.octahedral import (
    MAPS,
    fold_index,
    grid_uv,
    is_valid_size,
    octahedron_to_sphere,
    octahedron_to_square,
    sphere_to_octahedron,
    sphere_to_square,
    square_to_octahedron,
    square_to_sphere,
)


def _random_sphere(k, seed=0):
    s = np.random.default_rng(seed).normal(size=(k, 3))
    return s / np.linalg.norm(s, axis=1, keepdims=True)


def _spherical_triangle_area(a, b, c):
    """Van Oosterom-Strackee: tan(E / 2) = |a·(b×c)| / (1 + a·b + b·c + c·a)."""
    num = np.abs(np.einsum("...i,...i->...", a, np.cross(b, c)))
    den = 1 + np.einsum("...i,...i->...", a, b) + np.einsum("...i,...i->...", b, c) + np.einsum("...i,...i->...", c, a)
    return 2 * np.arctan2(num, den)


def test_square_to_octahedron_lands_on_octahedron_and_inverts():
    uv = np.random.default_rng(1).uniform(-1, 1, (20000, 2))
    p = square_to_octahedron(uv)
    np.testing.assert_allclose(np.abs(p).sum(axis=1), 1.0, atol=1e-15)
    inner = np.abs(uv).sum(axis=1) <= 1
    assert (p[inner, 2] >= 0).all() and (p[~inner, 2] < 0).all()
    np.testing.assert_allclose(p[inner, :2], uv[inner], atol=0)
    np.testing.assert_allclose(octahedron_to_square(p), uv, atol=1e-15)


@pytest.mark.parametrize("mapping", MAPS)
def test_round_trips(mapping):
    uv = np.random.default_rng(2).uniform(-1, 1, (50000, 2))
    s = square_to_sphere(uv, mapping=mapping)
    np.testing.assert_allclose(np.linalg.norm(s, axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(sphere_to_square(s, mapping=mapping), uv, atol=1e-13)
    pts = _random_sphere(50000)
    np.testing.assert_allclose(square_to_sphere(sphere_to_square(pts, mapping=mapping), mapping=mapping), pts, atol=1e-13)
    # the octahedron step keeps the octant
    p = sphere_to_octahedron(pts, mapping=mapping)
    assert (np.sign(p) == np.sign(pts)).all()
    np.testing.assert_allclose(octahedron_to_sphere(p, mapping=mapping), pts, atol=1e-13)


def test_inverse_is_accurate_near_the_poles():
    eps = np.array([1e-6, 1e-9, 1e-12])
    uv = np.stack([eps, eps], axis=1)  # next to the north pole
    s = square_to_sphere(uv)
    np.testing.assert_allclose(sphere_to_square(s), uv, rtol=1e-9)
    corner = 1 - uv  # next to the south pole (corner (1, 1))
    np.testing.assert_allclose(sphere_to_square(square_to_sphere(corner)), corner, rtol=0, atol=1e-15)


def test_radial_map_is_central_projection():
    uv = np.random.default_rng(3).uniform(-1, 1, (1000, 2))
    p = square_to_octahedron(uv)
    s = square_to_sphere(uv, mapping="radial")
    np.testing.assert_allclose(np.cross(s, p), 0, atol=1e-15)


def _cell_areas(n, mapping, sub=24):
    """Sphere area of every pixel cell of an n×n node grid, by fine spherical triangulation."""
    t = np.linspace(0, 1, sub + 1)
    cells = []
    h = 2 / (n - 1)
    for i in range(n - 1):
        for j in range(n - 1):
            u = -1 + h * (j + t)
            v = 1 - h * (i + t)
            uu, vv = np.meshgrid(u, v)
            s = square_to_sphere(np.stack([uu, vv], -1), mapping=mapping)
            a, b, c, d = s[:-1, :-1], s[:-1, 1:], s[1:, 1:], s[1:, :-1]
            cells.append((_spherical_triangle_area(a, b, c) + _spherical_triangle_area(a, c, d)).sum())
    return np.array(cells)


def test_equal_area_pixels_cover_equal_sphere_area():
    areas = _cell_areas(9, "equal_area")
    assert areas.sum() == pytest.approx(4 * np.pi, rel=1e-3)
    np.testing.assert_allclose(areas, 4 * np.pi / 64, rtol=2e-3)


def test_radial_pixels_do_not():
    areas = _cell_areas(9, "radial", sub=8)
    assert areas.max() / areas.min() > 2


def test_equal_area_jacobian_is_pi():
    rng = np.random.default_rng(4)
    uv = rng.uniform(-0.98, 0.98, (4000, 2))
    h = 1e-6
    # keep away from the kinks (axes, the equator diamond)
    ok = (np.abs(uv) > 1e-3).all(axis=1) & (np.abs(np.abs(uv).sum(axis=1) - 1) > 1e-3)
    uv = uv[ok]
    du = (square_to_sphere(uv + [h, 0]) - square_to_sphere(uv - [h, 0])) / (2 * h)
    dv = (square_to_sphere(uv + [0, h]) - square_to_sphere(uv - [0, h])) / (2 * h)
    jac = np.linalg.norm(np.cross(du, dv), axis=1)
    np.testing.assert_allclose(jac, np.pi, rtol=1e-5)


def test_fold_symmetry_of_the_map():
    x = np.linspace(-1, 1, 257)
    one = np.ones_like(x)
    for mapping in MAPS:
        for a, b in (((x, one), (-x, one)), ((x, -one), (-x, -one)), ((one, x), (one, -x)), ((-one, x), (-one, -x))):
            sa = square_to_sphere(np.stack(a, 1), mapping=mapping)
            sb = square_to_sphere(np.stack(b, 1), mapping=mapping)
            np.testing.assert_allclose(sa, sb, atol=1e-15)
        corners = square_to_sphere(np.array([[1, 1], [-1, 1], [1, -1], [-1, -1.0]]), mapping=mapping)
        np.testing.assert_allclose(corners, [[0, 0, -1]] * 4, atol=1e-15)


def test_grid_uv_is_exact_and_symmetric():
    for n in (3, 5, 17, 1025):
        g = grid_uv(n)
        assert g.shape == (n, n, 2)
        assert g[0, 0].tolist() == [-1.0, 1.0] and g[-1, -1].tolist() == [1.0, -1.0]
        assert np.array_equal(g[:, ::-1, 0], -g[:, :, 0]) and np.array_equal(g[::-1, :, 1], -g[:, :, 1])
        assert g[(n - 1) // 2, (n - 1) // 2].tolist() == [0.0, 0.0]


def test_fold_index():
    for n in (3, 5, 9, 33):
        c = fold_index(n)
        flat = c.ravel()
        assert np.array_equal(flat[flat], flat)  # idempotent
        assert len(np.unique(flat)) == (n - 1) ** 2 + 2
        assert np.array_equal(c[0], c[0, ::-1]) and np.array_equal(c[-1], c[-1, ::-1])
        assert np.array_equal(c[:, 0], c[::-1, 0]) and np.array_equal(c[:, -1], c[::-1, -1])
        assert c[0, 0] == c[0, -1] == c[-1, 0] == c[-1, -1]
        assert np.array_equal(c[1:-1, 1:-1].ravel(), np.arange(n * n).reshape(n, n)[1:-1, 1:-1].ravel())
        # glued nodes really are the same sphere point
        s = square_to_sphere(grid_uv(n)).reshape(-1, 3)
        np.testing.assert_allclose(s, s[flat], atol=1e-15)


def test_sizes_and_bad_input():
    assert [n for n in range(40) if is_valid_size(n)] == [3, 5, 9, 17, 33]
    for bad in (0, 1, 2, 4, 10, 1024, 2.5, True):
        with pytest.raises(ValueError, match="2\\^k \\+ 1"):
            grid_uv(bad)
    with pytest.raises(ValueError, match="mapping"):
        square_to_sphere(np.zeros((1, 2)), mapping="gnomonic")
    with pytest.raises(ValueError, match="shape"):
        square_to_sphere(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="zero vector"):
        sphere_to_square(np.zeros((1, 3)))

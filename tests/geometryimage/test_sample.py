"""Sampling a parameterized mesh into an octahedral geometry image."""

import numpy as np
import pytest

from geometryimage.channels import canonical_channel_order, channel_names, split_channels
from geometryimage.octahedral import grid_uv, square_to_sphere
from geometryimage.sample import sample
from toolkit.shapes import ellipsoid

AXES = np.array([2.0, 1.0, 0.5])


@pytest.fixture(scope="module")
def egg():
    return ellipsoid(tuple(AXES), 3)


def _sample(mesh, n, **kw):
    return sample(mesh.vertices, mesh.faces, mesh.vertex_attrs["sphere"], size=n, **kw)


@pytest.mark.parametrize("mapping", ["equal_area", "radial"])
def test_positions_are_the_surface_point_above_each_node(egg, mapping):
    # ellipsoid vertex = axes * sphere, so the sample on chord triangle (a, b, c) is axes * (λ·s),
    # and λ·s is parallel to the node's sphere point: P / axes ∥ node direction, exactly.
    n = 33
    img, ch = _sample(egg, n, mapping=mapping)
    assert img.shape == (n, n, 6) and ch == ["P.X", "P.Y", "P.Z", "N.X", "N.Y", "N.Z"]
    d = img[:, :, :3] / AXES
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    np.testing.assert_allclose(d, square_to_sphere(grid_uv(n), mapping=mapping), atol=1e-12)
    # ... and on the ellipsoid up to the chord sag of a level-3 mesh
    implicit = ((img[:, :, :3] / AXES) ** 2).sum(axis=2)
    assert np.abs(implicit - 1).max() < 0.02


def test_normals_are_unit_and_close_to_the_ellipsoid_normal(egg):
    img, _ = _sample(egg, 33)
    N = img[:, :, 3:6]
    np.testing.assert_allclose(np.linalg.norm(N, axis=2), 1.0, atol=1e-12)
    grad = img[:, :, :3] / AXES**2
    grad /= np.linalg.norm(grad, axis=2, keepdims=True)
    assert np.degrees(np.arccos(np.clip((N * grad).sum(axis=2), -1, 1))).max() < 10


def test_fold_symmetry_is_bit_exact(egg):
    img, _ = _sample(egg, 65)
    assert np.array_equal(img[0], img[0, ::-1])
    assert np.array_equal(img[-1], img[-1, ::-1])
    assert np.array_equal(img[:, 0], img[::-1, 0])
    assert np.array_equal(img[:, -1], img[::-1, -1])
    assert np.array_equal(img[0, 0], img[0, -1]) and np.array_equal(img[0, 0], img[-1, -1])
    np.testing.assert_allclose(img[0, 0, :3], [0, 0, -0.5], atol=1e-12)  # south pole of the ellipsoid


def test_attributes_are_interpolated_linearly(egg):
    colour = np.clip(egg.vertex_attrs["sphere"] * 0.5 + 0.5, 0, 1)
    attrs = {"color": colour, "height": egg.vertices[:, 2], "wide": np.tile(egg.vertices, 2)}
    img, ch = _sample(egg, 17, attributes=attrs)
    assert ch[6:] == ["color.R", "color.G", "color.B", "height", "wide.0", "wide.1", "wide.2", "wide.3", "wide.4", "wide.5"]
    groups = split_channels(img, ch)
    # a per-vertex copy of a coordinate interpolates to exactly that position channel
    np.testing.assert_allclose(groups["height"][:, :, 0], img[:, :, 2], atol=1e-14)
    np.testing.assert_allclose(groups["wide"][:, :, 3:], img[:, :, :3], atol=1e-14)
    assert groups["color"].min() >= 0 and groups["color"].max() <= 1


def test_explicit_normals_are_used(egg):
    fake = np.tile([0.0, 0.0, 2.0], (egg.n_vertices, 1))
    img, _ = _sample(egg, 9, normals=fake)
    np.testing.assert_allclose(img[:, :, 3:6], np.broadcast_to([0, 0, 1.0], (9, 9, 3)))


def test_deterministic(egg):
    a, _ = _sample(egg, 33)
    b, _ = _sample(egg, 33)
    assert np.array_equal(a, b)


def test_channel_names_and_order():
    assert channel_names("position", 3) == ["P.X", "P.Y", "P.Z"]
    assert channel_names("color", 4) == ["color.R", "color.G", "color.B", "color.A"]
    assert channel_names("u", 1) == ["u"]
    assert canonical_channel_order(sorted(["P.X", "P.Y", "P.Z", "N.X", "N.Y", "N.Z", "color.R", "color.G", "color.B"])) == [
        "P.X",
        "P.Y",
        "P.Z",
        "N.X",
        "N.Y",
        "N.Z",
        "color.R",
        "color.G",
        "color.B",
    ]


def test_bad_input(egg):
    with pytest.raises(ValueError, match="size"):
        _sample(egg, 16)
    with pytest.raises(ValueError, match="mapping"):
        _sample(egg, 9, mapping="cube")
    with pytest.raises(ValueError, match="sphere"):
        sample(egg.vertices, egg.faces, egg.vertex_attrs["sphere"][:-1], size=9)
    with pytest.raises(ValueError, match="reserved"):
        _sample(egg, 9, attributes={"normal": egg.vertices})
    with pytest.raises(ValueError, match="attribute 'c'"):
        _sample(egg, 9, attributes={"c": np.zeros(3)})

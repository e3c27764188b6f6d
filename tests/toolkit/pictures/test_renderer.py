"""toolkit.pictures.renderer: real pixels of every kind from each backend, views, colour bar, backend agreement."""

import numpy as np
import pytest

from toolkit import pictures as R
from toolkit.shapes import ellipsoid, icosphere

W, H = 160, 120
BG = np.array([255, 255, 255])


@pytest.fixture(scope="module")
def renderer():
    return R.get_renderer("auto")


@pytest.fixture(scope="module")
def software():
    return R.get_renderer("software")


@pytest.fixture(scope="module")
def ell():
    return ellipsoid((1.0, 0.7, 0.5), 3)


def perfect(level=3):
    m = icosphere(level)
    return m.with_attrs(vertex={"sphere": np.array(m.vertices)})


def object_mask(img):
    return np.abs(img.astype(int) - BG).sum(axis=2) > 6


def interior(mask):
    """Pixels whose 8 neighbours are all object (drops the anti-aliased silhouette)."""
    m = mask.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            m &= np.roll(np.roll(mask, dy, 0), dx, 1)
    return m


def _attrs(mesh):
    half = (np.asarray(mesh.vertices)[mesh.faces].mean(axis=1)[:, 0] < 0).astype(np.int8)
    return dict(mesh.vertex_attrs), {"half": half}


@pytest.mark.parametrize("kind", R.KINDS)
def test_each_kind_renders_real_pixels(kind, renderer, ell):
    va, fa = _attrs(ell)
    sc = R.scene_for(kind, ell.vertices, ell.faces, vertex_attrs=va, face_attrs=fa)
    img = R.render_scene(sc, view="front", width=W, height=H, renderer=renderer)
    assert img.shape == (H, W, 3) and img.dtype == np.uint8
    cover = object_mask(img).mean()
    assert 0.05 < cover < 0.95, cover


def test_chessboard_has_both_colours(renderer, ell):
    sc = R.scene_for("chessboard", ell.vertices, ell.faces, vertex_attrs=ell.vertex_attrs, checker_count=6)
    img = R.render_scene(sc, view="front", width=W, height=H, renderer=renderer, shading=False).astype(int)
    obj = object_mask(img).sum()
    for c in R.CHECKER_COLORS:
        near = (np.abs(img - np.rint(np.array(c) * 255)).max(axis=2) <= 3).sum()
        assert near > 0.25 * obj, (c, near, obj)


def test_area_map_of_a_perfect_sphere_is_uniform(renderer):
    m = perfect(3)
    sc = R.scene_for("area", m.vertices, m.faces, vertex_attrs=m.vertex_attrs)
    img = R.render_scene(sc, view="front", width=W, height=H, renderer=renderer, shading=False, colorbar=False)
    inner = interior(object_mask(img))
    assert inner.mean() > 0.2
    px = img[inner].astype(int)
    expected = np.rint(R.diverging(np.array([0.0]))[0] * 255)
    assert np.abs(px - expected).max() <= 1


def test_area_map_of_an_ellipsoid_is_not_uniform(renderer, ell):
    """The uniformity check above can fail: a real distortion gives many colours."""
    sc = R.scene_for("area", ell.vertices, ell.faces, vertex_attrs=ell.vertex_attrs)
    img = R.render_scene(sc, view="front", width=W, height=H, renderer=renderer, shading=False, colorbar=False)
    px = img[interior(object_mask(img))].astype(int)
    assert np.ptp(px, axis=0).max() > 60


def test_colorbar_is_drawn(renderer, ell):
    sc = R.scene_for("angle", ell.vertices, ell.faces, vertex_attrs=ell.vertex_attrs)
    img = R.render_scene(sc, view="front", width=320, height=240, renderer=renderer)
    strip = img[:, -(320 // 7) :].astype(int)
    top = np.rint(R.sequential(np.array([1.0]))[0] * 255)
    bottom = np.rint(R.sequential(np.array([0.0]))[0] * 255)
    for c in (top, bottom):
        assert (np.abs(strip - c).max(axis=2) <= 8).sum() > 20


@pytest.mark.parametrize("view, width", [("front", 80), ("front", 100), ("all", 160), ("all", 200)])
def test_a_picture_too_narrow_for_its_colour_bar_is_drawn_without_it(renderer, ell, view, width):
    sc = R.scene_for("angle", ell.vertices, ell.faces, vertex_attrs=ell.vertex_attrs)
    img = R.render_scene(sc, view=view, width=width, height=64, renderer=renderer)
    assert img.shape == (64, width, 3)
    top = np.rint(R.sequential(np.array([1.0]))[0] * 255)
    # no bar: the right-most columns hold no run of the colour map's top colour
    strip = img[:, -max(4, width // 7) :].astype(int)
    assert (np.abs(strip - top).max(axis=2) <= 8).sum() < 10
    assert object_mask(img).sum() > 0.05 * img.shape[0] * img.shape[1]


def test_normals_on_sphere_front_centre_is_plus_z(renderer):
    m = perfect(3)
    sc = R.scene_for("normals", m.vertices, m.faces, vertex_attrs=m.vertex_attrs, on_sphere=True)
    img = R.render_scene(sc, view="front", width=W, height=H, renderer=renderer, shading=False)
    centre = img[H // 2 - 1 : H // 2 + 1, W // 2 - 1 : W // 2 + 1].reshape(-1, 3).mean(axis=0)
    assert np.abs(centre - [127.5, 127.5, 255]).max() < 8


def test_seam_and_wireframe_draw_lines(renderer):
    m = perfect(2)
    half = (np.asarray(m.vertices)[m.faces].mean(axis=1)[:, 0] < 0).astype(np.int8)
    sc = R.scene_for("seam", m.vertices, m.faces, face_attrs={"half": half})
    assert sc.info["cut_edges"] > 0
    img = R.render_scene(sc, view="front", width=W, height=H, renderer=renderer).astype(int)
    red = (img[..., 0] > 150) & (img[..., 1] < 80) & (img[..., 2] < 80)
    assert red.sum() > H // 2  # the cut x = 0 runs top to bottom in the front view
    sc = R.scene_for("wireframe", m.vertices, m.faces)
    img = R.render_scene(sc, view="front", width=W, height=H, renderer=renderer).astype(int)
    dark = img.max(axis=2) < 90
    assert 0.02 < dark.sum() / object_mask(img).sum() < 0.9


def test_view_all_tiles_four_views(renderer, ell):
    sc = R.scene_for("normals", ell.vertices, ell.faces, on_sphere=False)
    img = R.render_scene(sc, view="all", width=W, height=H, renderer=renderer)
    assert img.shape == (H, W, 3)
    for r in range(2):
        for c in range(2):
            tile = img[r * (H // 2) : (r + 1) * (H // 2), c * (W // 2) : (c + 1) * (W // 2)]
            assert 0.03 < object_mask(tile).mean() < 0.95


def test_backends_agree(renderer, software, ell):
    if renderer.name != "open3d":
        pytest.skip("Open3D rendering unavailable here")
    sc = R.scene_for("area", ell.vertices, ell.faces, vertex_attrs=ell.vertex_attrs)
    a = R.render_scene(sc, width=W, height=H, renderer=renderer, colorbar=False).astype(int)
    b = R.render_scene(sc, width=W, height=H, renderer=software, colorbar=False).astype(int)
    ma, mb = object_mask(a), object_mask(b)
    assert (ma ^ mb).mean() < 0.02
    both = interior(ma & mb)
    assert np.median(np.abs(a[both] - b[both]).max(axis=1)) <= 4

"""toolkit.render: colour maps, checker, subdivision, camera, PNG, and real pixels from each backend."""

import numpy as np
import pytest

from toolkit import render as R
from toolkit.errors import PreconditionError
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
    return (np.abs(img.astype(int) - BG).sum(axis=2) > 6)


def interior(mask):
    """Pixels whose 8 neighbours are all object (drops the anti-aliased silhouette)."""
    m = mask.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            m &= np.roll(np.roll(mask, dy, 0), dx, 1)
    return m


# ------------------------------------------------------------------ pure parts
def test_colormaps_endpoints_and_centre():
    assert np.allclose(R.diverging(np.array([0.0])), R.diverging(np.array([0.0]))[0])
    c = R.diverging(np.array([-1.0, 0.0, 1.0]))
    assert c[0, 2] > c[0, 0] and c[2, 0] > c[2, 2]  # blue end, red end
    assert np.allclose(c[1], c[1, 0])  # neutral grey centre
    assert not np.allclose(c[1], 1.0)  # distinct from the white background
    s = R.sequential(np.linspace(0, 1, 11))
    lum = s @ np.array([0.2126, 0.7152, 0.0722])
    assert np.all(np.diff(lum) > 0)
    assert np.allclose(R.diverging(np.array([np.nan])), R._NAN_COLOR)
    assert np.allclose(R.apply_colormap(np.array([5.0]), "diverging", -5, 5), c[2])


def test_checker_parity_and_angles():
    pts = np.array([[0, 1, 0], [0, -1, 0], [0, 0, 1], [1, 0, 0]], float)
    theta, phi = R.sphere_angles(pts)
    assert np.allclose(theta, [0, np.pi, np.pi / 2, np.pi / 2])
    assert np.allclose(phi[2:], [0, np.pi / 2])
    rng = np.random.default_rng(0)
    p = rng.normal(size=(5000, 3))
    par = R.checker_parity(p, 4)
    assert set(np.unique(par)) == {0, 1}
    assert 0.4 < par.mean() < 0.6  # equal-angle cells: half the directions each colour (by symmetry)
    # crossing one cell boundary in φ flips the colour
    a = np.array([[np.sin(0.3), 0.2, np.cos(0.3)]])
    b = np.array([[np.sin(0.3 + np.pi / 4), 0.2, np.cos(0.3 + np.pi / 4)]])
    assert R.checker_parity(a, 4)[0] != R.checker_parity(b, 4)[0]


@pytest.mark.parametrize("n", [1, 2, 5])
def test_subdivision_template_tiles_the_triangle(n):
    t = R.subdivision_template(n)
    assert t.shape == (n * n, 3, 3)
    assert np.allclose(t.sum(axis=2), 1.0) and (t >= -1e-12).all()
    tri = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    sub = np.einsum("scw,wd->scd", t, tri)
    cross = np.cross(sub[:, 1] - sub[:, 0], sub[:, 2] - sub[:, 0])[:, 2]
    assert (cross > 0).all()  # orientation kept
    assert np.isclose(0.5 * cross.sum(), 0.5)  # areas sum to the parent's


def test_face_measures_of_identity_and_ellipsoid(ell):
    m = perfect(2)
    assert np.allclose(R.face_log_area_ratio(m.vertices, m.faces, m.vertex_attrs["sphere"]), 0.0, atol=1e-12)
    assert np.allclose(R.face_angle_distortion(m.vertices, m.faces, m.vertex_attrs["sphere"]), 0.0, atol=1e-9)
    x = R.face_log_area_ratio(ell.vertices, ell.faces, ell.vertex_attrs["sphere"])
    # normalised ratios: the area-weighted mean of 2^x over the model is exactly 1
    a = ell.face_areas / ell.face_areas.sum()
    assert np.isclose((a * 2.0 ** x).sum(), 1.0)
    assert x.std() > 0.05


def test_fit_camera_keeps_every_point_in_frame(ell):
    pts = np.array(ell.vertices) * 3.0 + 7.0
    for view in R.VIEWS:
        cam = R.fit_camera(pts, view, aspect=W / H)
        x, y, z = cam.project(pts, W, H)
        assert (z > 0).all()
        assert x.min() >= 0 and x.max() <= W and y.min() >= 0 and y.max() <= H
        assert (x.max() - x.min()) > 0.3 * W or (y.max() - y.min()) > 0.3 * H  # and fills it reasonably
    with pytest.raises(PreconditionError):
        R.fit_camera(pts, "sideways")


def test_png_roundtrip(tmp_path):
    rng = np.random.default_rng(1)
    img = rng.integers(0, 256, size=(7, 11, 3), dtype=np.uint8)
    path = R.write_png(str(tmp_path / "a.png"), img)
    assert np.array_equal(R.read_png(path), img)
    PIL = pytest.importorskip("PIL.Image")
    assert np.array_equal(np.asarray(PIL.open(path).convert("RGB")), img)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp file left


def test_kind_errors(ell):
    m = icosphere(1)
    with pytest.raises(PreconditionError, match="sphere"):
        R.scene_for("chessboard", m.vertices, m.faces)
    with pytest.raises(PreconditionError, match="seam"):
        R.scene_for("seam", m.vertices, m.faces)
    with pytest.raises(PreconditionError, match="kind"):
        R.scene_for("zebra", m.vertices, m.faces)


# ------------------------------------------------------------------ real pixels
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
    strip = img[:, -(320 // 7):].astype(int)
    top = np.rint(R.sequential(np.array([1.0]))[0] * 255)
    bottom = np.rint(R.sequential(np.array([0.0]))[0] * 255)
    for c in (top, bottom):
        assert (np.abs(strip - c).max(axis=2) <= 8).sum() > 20


def test_normals_on_sphere_front_centre_is_plus_z(renderer):
    m = perfect(3)
    sc = R.scene_for("normals", m.vertices, m.faces, vertex_attrs=m.vertex_attrs, on_sphere=True)
    img = R.render_scene(sc, view="front", width=W, height=H, renderer=renderer, shading=False)
    centre = img[H // 2 - 1:H // 2 + 1, W // 2 - 1:W // 2 + 1].reshape(-1, 3).mean(axis=0)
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
            tile = img[r * (H // 2):(r + 1) * (H // 2), c * (W // 2):(c + 1) * (W // 2)]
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

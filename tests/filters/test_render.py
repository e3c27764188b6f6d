"""filters.render: the declared filter writes a real PNG atomically and passes the mesh through."""

import numpy as np
import pytest

from filters.render import FILTER, render
from toolkit.errors import MeshIOError, ParamError, PreconditionError
from toolkit.pictures import CHECKER_COLORS, read_png
from toolkit.shapes import ellipsoid, icosphere


@pytest.fixture(scope="module")
def ell():
    return ellipsoid((1.0, 0.6, 0.4), 3)


def test_writes_png_of_the_requested_size_and_passes_mesh_through(tmp_path, ell):
    path = tmp_path / "sub" / "cb.png"
    out, report = FILTER.run(ell, kind="chessboard", width=200, height=150, path=str(path), shading="flat")
    assert out.fingerprint == ell.fingerprint and set(out.vertex_attrs) == set(ell.vertex_attrs)
    img = read_png(str(path))
    assert img.shape == (150, 200, 3)
    assert report["path"] == str(path) and report["backend"] in ("open3d", "software")
    for c in CHECKER_COLORS:
        assert (np.abs(img.astype(int) - np.rint(np.array(c) * 255)).max(axis=2) <= 3).sum() > 500
    assert [p.name for p in path.parent.iterdir()] == ["cb.png"]  # no temp file left behind


def test_refuses_to_overwrite_without_force(tmp_path, ell):
    path = tmp_path / "a.png"
    FILTER.run(ell, kind="normals", width=64, height=48, path=str(path))
    before = path.read_bytes()
    with pytest.raises(MeshIOError, match="exists"):
        FILTER.run(ell, kind="area", width=64, height=48, path=str(path))
    assert path.read_bytes() == before
    FILTER.run(ell, kind="area", width=64, height=48, path=str(path), force=True)
    assert path.read_bytes() != before


def test_kinds_needing_a_parameterization_say_so(tmp_path):
    m = icosphere(2)
    with pytest.raises(PreconditionError, match="sphere"):
        FILTER.run(m, kind="angle", path=str(tmp_path / "x.png"))
    assert not (tmp_path / "x.png").exists()
    FILTER.run(m, kind="wireframe", width=64, height=48, path=str(tmp_path / "w.png"))  # needs none


def test_params_are_validated():
    m = icosphere(1)
    with pytest.raises(ParamError, match="kind"):
        FILTER.run(m, kind="zebra")
    with pytest.raises(ParamError, match="width"):
        FILTER.run(m, width=4)


def test_core_on_sphere_differs_from_model(ell):
    a, info = render(ell.vertices, ell.faces, kind="area", vertex_attrs=ell.vertex_attrs, width=96, height=72)
    b, _ = render(ell.vertices, ell.faces, kind="area", vertex_attrs=ell.vertex_attrs, width=96, height=72, on_sphere=True)
    cover = lambda img: (img.min(axis=2) < 250).mean()  # noqa: E731
    assert cover(b) > cover(a)  # the unit sphere fills more of the frame than the flat ellipsoid
    assert info["vmax"] > 0

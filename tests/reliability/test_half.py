"""Half-precision geometry images do not depend on scale or position; contradictory options are usage errors.

Half floats hold 11 significant bits between about 6e-5 and 65504, so positions are stored relative
to the bounding box (:mod:`geometryimage.precision`): the same shape at 1e-6, 1e12 or moved far
from the origin picks the same size and the same relative error, and the file rebuilds the very
mesh that was measured.
"""

import numpy as np
import pytest
from clirun import refused, symsphere

from toolkit import registry
from toolkit.io import write_mesh
from toolkit.shapes import ellipsoid


@pytest.fixture(scope="module")
def shape():
    return ellipsoid((1.0, 0.7, 0.5), 3)  # carries its exact parameterization


def _half(mesh, **kw):
    return registry.get("geometry_image").run(mesh, pixel_type="half", error="0.5%", **kw)


@pytest.mark.parametrize("scale, shift", [(1e-6, 0.0), (1e12, 0.0), (1.0, 1e4), (1e-6, -3e-3)])
def test_half_images_pick_the_same_size_and_error_at_any_scale(shape, scale, shift):
    ref = _half(shape)[1]
    got = _half(shape.replace(vertices=shape.vertices * scale + shift))[1]
    assert got["error_met"] and got["size"] == ref["size"]
    assert got["error_pct"] == pytest.approx(ref["error_pct"], rel=0.02)


def test_a_half_file_rebuilds_the_mesh_that_was_measured(shape, tmp_path):
    big = shape.replace(vertices=shape.vertices * 1e12 + 5e12)
    out, report = _half(big, path=str(tmp_path / "h.exr"))
    back, _ = registry.get("geometry_image_read").run(path=str(tmp_path / "h.exr"))
    assert np.array_equal(back.vertices, out.vertices)  # bit for bit: the file holds what was measured
    assert np.abs(back.vertices - big.vertices.mean(axis=0)).max() < 2e12
    assert back.meta["geometry_image"]["pixel_type"] == "half"


def test_a_float_image_is_unchanged_by_the_half_encoding(shape):
    out, _ = registry.get("geometry_image").run(shape, pixel_type="float", size=17)
    assert "position_scale" not in out.meta["geometry_image"]


def test_half_and_a_float_pixel_type_together_are_a_usage_error(tmp_path):
    write_mesh(ellipsoid((1.0, 0.7, 0.5), 2), str(tmp_path / "s.ply"))
    code, lines = symsphere(["gim", "s.ply", "--sphere", "s.ply", "--half", "--pixel-type", "float", "-o", "g.exr"], tmp_path)
    assert code == 2 and "not allowed with argument --half" in lines[-1], lines
    assert not (tmp_path / "g.exr").exists()


@pytest.mark.parametrize("scale", [-1.0, float("nan")])
def test_a_hostile_position_frame_is_refused(shape, tmp_path, scale):
    out, _ = _half(shape)
    record = dict(out.meta["geometry_image"], position_scale=scale)
    from geometryimage.exr import write_geometry_image

    write_geometry_image(str(tmp_path / "h.exr"), record)
    refused(["gim-mesh", "h.exr", "-o", "m.ply"], tmp_path, ["h.exr: header position_offset", "position_scale"])


@pytest.mark.parametrize(
    "args, phrase",
    [
        (
            ["gim", "s.ply", "--sphere", "s.ply", "--size", 17, "--max-size", 9, "-o", "g.exr"],
            "--max-size applies only when --error picks the size",
        ),
        (
            ["remesh", "s.ply", "--sphere", "s.ply", "--level", 2, "--max-faces", 100, "-o", "r.ply"],
            "--max-faces applies only to the adaptive remesh",
        ),
        (
            ["remesh", "s.ply", "--sphere", "s.ply", "--level", 2, "--max-level", 3, "-o", "r.ply"],
            "--max-level applies only to the adaptive remesh",
        ),
    ],
)
def test_options_the_chosen_mode_would_ignore_are_usage_errors(tmp_path, args, phrase):
    write_mesh(ellipsoid((1.0, 0.7, 0.5), 2), str(tmp_path / "s.ply"))
    code, lines = symsphere(args, tmp_path)
    assert code == 2 and len(lines) == 1 and phrase in lines[0], lines
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.ply"]

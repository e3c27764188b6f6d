"""Measured errors do not depend on absolute scale: the same shape at 1e-6 … 1e12 gives the same percentages."""

import pytest

from toolkit import registry
from toolkit.shapes import ellipsoid


@pytest.fixture(scope="module")
def shape():
    return ellipsoid((1.0, 0.7, 0.5), 3)  # carries its exact parameterization


@pytest.mark.parametrize("scale", [1e-6, 1e6, 1e12])
def test_remesh_and_geometry_image_errors_are_scale_free(shape, scale):
    big = shape.replace(vertices=shape.vertices * scale)
    ref_u = registry.get("remesh_uniform").run(shape, level=2, measure=True)[1]
    got_u = registry.get("remesh_uniform").run(big, level=2, measure=True)[1]
    assert got_u["hausdorff_pct"] == pytest.approx(ref_u["hausdorff_pct"], rel=0.01)
    assert got_u["hausdorff"] == pytest.approx(ref_u["hausdorff"] * scale, rel=0.01)
    ref_a = registry.get("remesh_adaptive").run(shape, error="1%")[1]
    got_a = registry.get("remesh_adaptive").run(big, error="1%")[1]
    assert got_a["error_met"] and got_a["faces"] == ref_a["faces"]
    assert got_a["hausdorff_pct"] == pytest.approx(ref_a["hausdorff_pct"], rel=0.01)
    ref_g = registry.get("geometry_image").run(shape, error="1%")[1]
    got_g = registry.get("geometry_image").run(big, error="1%")[1]
    assert got_g["error_met"] and got_g["size"] == ref_g["size"]
    assert got_g["error_pct"] == pytest.approx(ref_g["error_pct"], rel=0.01)

import pytest

from filters.mesh_check import FILTER
from toolkit import shapes
from toolkit.errors import MeshValidationError


def test_check_reports_and_fails_when_strict():
    _, report = FILTER.run(shapes.icosphere(2))
    assert report["problems"] == [] and report["topology"]["genus"] == 0
    _, report = FILTER.run(shapes.torus(), strict=False)
    assert report["topology"]["genus"] == 1
    with pytest.raises(MeshValidationError, match="genus 1"):
        FILTER.run(shapes.torus())

"""Fixtures shared by the reliability tests."""

import pytest

from toolkit.io import write_mesh
from toolkit.shapes import ellipsoid


@pytest.fixture()
def work(tmp_path):
    """A folder with an ellipsoid ``a.ply`` and ``s.ply``, the same mesh carrying its exact parameterization."""
    m = ellipsoid((1.0, 0.7, 0.5), 2)
    write_mesh(m.replace(vertex_attrs={}), str(tmp_path / "a.ply"))
    write_mesh(m, str(tmp_path / "s.ply"))
    return tmp_path

import numpy as np
import pytest

from filters.read import FILTER
from toolkit import shapes
from toolkit.errors import ParamError
from toolkit.io import write_mesh


def test_read_matches_file(tmp_path):
    m = shapes.icosphere(2)
    write_mesh(m, tmp_path / "a.ply")
    out, report = FILTER.run(path=str(tmp_path / "a.ply"))
    np.testing.assert_array_equal(out.vertices, m.vertices)
    assert report["n_faces"] == 320


def test_missing_file(tmp_path):
    with pytest.raises(ParamError, match="file not found"):
        FILTER.run(path=str(tmp_path / "none.ply"))

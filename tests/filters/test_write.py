import numpy as np
import pytest

from filters.write import FILTER
from toolkit import shapes
from toolkit.errors import MeshIOError
from toolkit.io import read_mesh


def test_write_passes_mesh_through_and_respects_force(tmp_path):
    m = shapes.icosphere(1)
    out, report = FILTER.run(m, path=str(tmp_path / "o.off"))
    assert out is m
    np.testing.assert_allclose(read_mesh(tmp_path / "o.off").vertices, m.vertices, atol=1e-5)
    with pytest.raises(MeshIOError, match="output exists"):
        FILTER.run(m, path=str(tmp_path / "o.off"))
    FILTER.run(m, path=str(tmp_path / "o.off"), force=True)

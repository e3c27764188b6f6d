"""The geometry_image_read filter (EXR → mesh); the export side is in test_geometry_image.py."""

import numpy as np
import pytest

from filters.geometry_image_read import FILTER, geometry_image_read
from geometryimage.exr import write_exr
from geometryimage.octahedral import grid_uv, square_to_sphere
from toolkit.errors import MeshIOError
from toolkit.validate import topology


def _write(path, n=9, mapping="radial", scale=3.0):
    s = square_to_sphere(grid_uv(n), mapping=mapping)
    return write_exr(
        path,
        np.concatenate([scale * s, s], axis=2),
        ["P.X", "P.Y", "P.Z", "N.X", "N.Y", "N.Z"],
        metadata={"layout": "octahedral", "octahedral_map": mapping},
    )


def test_reads_and_rebuilds(tmp_path):
    path = _write(tmp_path / "s.exr")
    mesh, rep = FILTER.run(path=path)
    assert rep["size"] == 9 and rep["n_vertices"] == 66 and rep["octahedral_map"] == "radial"
    t = topology(mesh)
    assert t.is_closed_genus0 and t.outward
    # the sphere attribute follows the map named in the header
    np.testing.assert_allclose(mesh.vertices, 3 * mesh.vertex_attrs["sphere"], atol=1e-6)
    core = geometry_image_read(path)
    assert core.fingerprint == mesh.fingerprint


def test_bad_files(tmp_path):
    with pytest.raises(MeshIOError, match="2\\^k"):
        write_exr(tmp_path / "r.exr", np.zeros((8, 8, 3)), ["P.X", "P.Y", "P.Z"])
        geometry_image_read(str(tmp_path / "r.exr"))
    write_exr(tmp_path / "n.exr", np.zeros((9, 9, 3)), ["N.X", "N.Y", "N.Z"])
    with pytest.raises(MeshIOError, match="P.X"):
        geometry_image_read(str(tmp_path / "n.exr"))

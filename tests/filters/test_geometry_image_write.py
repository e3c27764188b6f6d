"""geometry_image_write: the EXR of a geometry_image output, written once and read back as it was."""

import numpy as np
import pytest

from geometryimage.exr import read_exr
from toolkit import registry
from toolkit.errors import MeshIOError, PreconditionError
from toolkit.graph import Graph
from toolkit.shapes import ellipsoid


@pytest.fixture(scope="module")
def image_mesh():
    m = ellipsoid((1.0, 0.7, 0.5), 2)  # carries its exact parameterization as 'sphere'
    out, _ = registry.get("geometry_image").run(m, size=9, pixel_type="half", compression="zips")
    return out


def test_writes_the_image_as_computed(image_mesh, tmp_path):
    path = tmp_path / "e.exr"
    out, rep = registry.get("geometry_image_write").run(image_mesh, path=str(path))
    record = image_mesh.meta["geometry_image"]
    array, channels, meta = read_exr(path)
    assert rep["size"] == 9 and channels == record["channels"]
    np.testing.assert_array_equal(array, record["array"])  # half values round-trip exactly
    assert meta["compression"].startswith("zips") and meta["params"]["pixel_type"] == "half"
    assert meta["params"]["path"] == str(path) and meta["error"] == pytest.approx(record["error"])
    assert out.meta["geometry_image"]["path"] == rep["path"] == str(path)
    assert out.fingerprint == image_mesh.fingerprint  # geometry passes through


def test_refuses_to_replace_and_needs_an_image(image_mesh, tmp_path):
    path = tmp_path / "e.exr"
    registry.get("geometry_image_write").run(image_mesh, path=str(path))
    before = path.read_bytes()
    with pytest.raises(MeshIOError, match="exists"):
        registry.get("geometry_image_write").run(image_mesh, path=str(path))
    assert path.read_bytes() == before
    with pytest.raises(PreconditionError, match="geometry_image"):
        registry.get("geometry_image_write").run(ellipsoid((1.0, 0.7, 0.5), 1), path=str(tmp_path / "x.exr"))
    assert not (tmp_path / "x.exr").exists()


def test_as_a_graph_node(tmp_path):
    m = ellipsoid((1.0, 0.7, 0.5), 2)
    src = tmp_path / "e.ply"
    from toolkit.io import write_mesh

    write_mesh(m, str(src))
    g = Graph()
    g.add("scan", "read", path=str(src))
    g.add("gim", "geometry_image", ["scan"], size=5)
    g.add("exr", "geometry_image_write", ["gim"], path=str(tmp_path / "g.exr"))
    result = g.run()
    array, _, meta = read_exr(tmp_path / "g.exr")
    assert array.shape[:2] == (5, 5) and meta["size"] == 5
    assert (tmp_path / "g.exr.provenance.json").exists()
    assert result.reports["exr"]["path"] == str(tmp_path / "g.exr")

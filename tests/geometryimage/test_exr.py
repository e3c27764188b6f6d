"""EXR round trip through OpenImageIO and the OpenEXR package."""

import os

import numpy as np
import pytest

from geometryimage.exr import read_exr, write_exr
from geometryimage.octahedral import grid_uv, square_to_sphere
from geometryimage.preview import normal_preview, write_normal_preview
from toolkit.errors import MeshIOError

CHANNELS = ["P.X", "P.Y", "P.Z", "N.X", "N.Y", "N.Z", "color.R", "color.G", "color.B"]
META = {
    "layout": "octahedral",
    "octahedral_map": "equal_area",
    "size": 33,
    "bbox": [-2.0, -1.0, -0.5, 2.0, 1.0, 0.5],
    "source_fingerprint": "0123abcd",
    "params": {"size": 0, "error": "0.5%"},
    "error": {"hausdorff": 0.0125, "psnr": 61.5, "met": True},
}


@pytest.fixture(scope="module")
def image():
    n = 33
    s = square_to_sphere(grid_uv(n))
    rng = np.random.default_rng(0)
    return np.concatenate([s * [2, 1, 0.5], s, rng.random((n, n, 3))], axis=2)


@pytest.mark.parametrize("compression", ["zip", "zips", "zstd", "piz", "none"])
def test_round_trip_oiio(tmp_path, image, compression):
    path = write_exr(tmp_path / "g.exr", image, CHANNELS, metadata=META, compression=compression)
    arr, ch, meta = read_exr(path)
    assert ch == CHANNELS
    assert arr.dtype == np.float32 and np.array_equal(arr, image.astype(np.float32))
    assert meta["compression"].split(":")[0] == compression and meta["pixel_type"] == "float"
    for key, value in META.items():
        assert meta[key] == value
    assert os.listdir(tmp_path) == ["g.exr"]  # no temp file left


def test_round_trip_openexr_package(tmp_path, image):
    import OpenEXR

    path = write_exr(tmp_path / "g.exr", image, CHANNELS, metadata=META)
    with OpenEXR.File(path, separate_channels=True) as f:
        chans = f.channels()
        header = f.header()
        assert sorted(chans) == sorted(CHANNELS)  # stored sorted by name
        for k, name in enumerate(CHANNELS):
            assert np.array_equal(chans[name].pixels, image[:, :, k].astype(np.float32))
        assert header["symsphere:layout"] == "octahedral"
        assert list(header["symsphere:bbox"]) == META["bbox"]
    arr, ch, meta = read_exr(path, backend="openexr")
    assert ch == CHANNELS and np.array_equal(arr, image.astype(np.float32))
    assert {k: meta[k] for k in META} == META


def test_half(tmp_path, image):
    path = write_exr(tmp_path / "h.exr", image, CHANNELS, dtype="half")
    for backend in ("oiio", "openexr"):
        arr, ch, meta = read_exr(path, backend=backend)
        assert meta["pixel_type"] == "half"
        assert np.array_equal(arr, image.astype(np.float16).astype(np.float32))


def test_foreign_file_gets_canonical_channel_order(tmp_path, image):
    import OpenImageIO as oiio

    path = str(tmp_path / "plain.exr")
    order = ["N.X", "N.Y", "N.Z", "P.X", "P.Y", "P.Z"]
    spec = oiio.ImageSpec(33, 33, 6, oiio.FLOAT)
    spec.channelnames = tuple(order)
    out = oiio.ImageOutput.create(path)
    out.open(path, spec)
    out.write_image(np.ascontiguousarray(image[:, :, [3, 4, 5, 0, 1, 2]], dtype=np.float32))
    out.close()
    arr, ch, meta = read_exr(path)
    assert ch == CHANNELS[:6]
    assert np.array_equal(arr, image[:, :, :6].astype(np.float32))


def test_failed_write_keeps_the_old_file(tmp_path, image):
    path = write_exr(tmp_path / "g.exr", image, CHANNELS)
    before = open(path, "rb").read()
    bad = image.copy()
    bad[0, 0, 0] = np.inf
    with pytest.raises(ValueError, match="non-finite"):
        write_exr(path, bad, CHANNELS)
    assert open(path, "rb").read() == before and os.listdir(tmp_path) == ["g.exr"]


def test_bad_input(tmp_path, image):
    with pytest.raises(ValueError, match="channel"):
        write_exr(tmp_path / "a.exr", image, CHANNELS[:-1])
    with pytest.raises(ValueError, match="compression"):
        write_exr(tmp_path / "a.exr", image, CHANNELS, compression="lzw")
    with pytest.raises(ValueError, match="dtype"):
        write_exr(tmp_path / "a.exr", image, CHANNELS, dtype="double")
    (tmp_path / "file").write_text("x")
    with pytest.raises(MeshIOError, match="cannot make the folder"):
        write_exr(tmp_path / "file" / "a.exr", image, CHANNELS)
    write_exr(tmp_path / "missing" / "a.exr", image, CHANNELS)  # a missing folder is made when writing
    assert (tmp_path / "missing" / "a.exr").exists()
    with pytest.raises(MeshIOError, match="not found"):
        read_exr(tmp_path / "nothing.exr")


def test_normal_preview(tmp_path, image):
    rgb = normal_preview(image)
    assert rgb.dtype == np.uint8 and rgb.shape == (33, 33, 3)
    np.testing.assert_array_equal(rgb, np.rint((image[:, :, 3:6] + 1) * 127.5).astype(np.uint8))
    path = write_normal_preview({"array": image, "channels": CHANNELS}, tmp_path / "n.png")
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(path)
    back = inp.read_image(format="uint8")
    inp.close()
    assert np.array_equal(back, rgb)

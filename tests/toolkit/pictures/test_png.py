"""toolkit.pictures.png: write and read back a PNG, also through Pillow, with no temp file left."""

import numpy as np
import pytest

from toolkit.pictures import png as P


def test_png_roundtrip(tmp_path):
    rng = np.random.default_rng(1)
    img = rng.integers(0, 256, size=(7, 11, 3), dtype=np.uint8)
    path = P.write_png(str(tmp_path / "a.png"), img)
    assert np.array_equal(P.read_png(path), img)
    PIL = pytest.importorskip("PIL.Image")
    assert np.array_equal(np.asarray(PIL.open(path).convert("RGB")), img)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp file left


def test_read_png_rejects_what_is_not_8_bit_rgb(tmp_path):
    with pytest.raises(ValueError, match="not a PNG"):
        P.read_png(b"GIF89a")
    with pytest.raises(ValueError, match="IHDR"):
        P.read_png(b"\x89PNG\r\n\x1a\n")
    Image = pytest.importorskip("PIL.Image")
    Image.fromarray(np.zeros((3, 4), np.uint8)).save(tmp_path / "grey.png")
    with pytest.raises(ValueError, match="colour type 0"):
        P.read_png(str(tmp_path / "grey.png"))
    rgba = np.random.default_rng(2).integers(0, 256, size=(3, 4, 4), dtype=np.uint8)
    Image.fromarray(rgba).save(tmp_path / "rgba.png")
    assert np.array_equal(P.read_png(str(tmp_path / "rgba.png")), rgba[..., :3])  # alpha dropped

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

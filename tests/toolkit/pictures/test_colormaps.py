"""toolkit.pictures.colormaps: the diverging and sequential maps, their ends, centre and NaN colour."""

import numpy as np

from toolkit.pictures import colormaps as C


def test_colormaps_endpoints_and_centre():
    assert np.allclose(C.diverging(np.array([0.0])), C.diverging(np.array([0.0]))[0])
    c = C.diverging(np.array([-1.0, 0.0, 1.0]))
    assert c[0, 2] > c[0, 0] and c[2, 0] > c[2, 2]  # blue end, red end
    assert np.allclose(c[1], c[1, 0])  # neutral grey centre
    assert not np.allclose(c[1], 1.0)  # distinct from the white background
    s = C.sequential(np.linspace(0, 1, 11))
    lum = s @ np.array([0.2126, 0.7152, 0.0722])
    assert np.all(np.diff(lum) > 0)
    assert np.allclose(C.diverging(np.array([np.nan])), C.NAN_COLOR)
    assert np.allclose(C.apply_colormap(np.array([5.0]), "diverging", -5, 5), c[2])

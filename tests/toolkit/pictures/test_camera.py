"""toolkit.pictures.camera: a fitted camera keeps the object in frame from every view."""

import numpy as np
import pytest

from toolkit.errors import PreconditionError
from toolkit.pictures import camera as C
from toolkit.shapes import ellipsoid

W, H = 160, 120


@pytest.fixture(scope="module")
def ell():
    return ellipsoid((1.0, 0.7, 0.5), 3)


def test_fit_camera_keeps_every_point_in_frame(ell):
    pts = np.array(ell.vertices) * 3.0 + 7.0
    for view in C.VIEWS:
        cam = C.fit_camera(pts, view, aspect=W / H)
        x, y, z = cam.project(pts, W, H)
        assert (z > 0).all()
        assert x.min() >= 0 and x.max() <= W and y.min() >= 0 and y.max() <= H
        assert (x.max() - x.min()) > 0.3 * W or (y.max() - y.min()) > 0.3 * H  # and fills it reasonably
    with pytest.raises(PreconditionError):
        C.fit_camera(pts, "sideways")

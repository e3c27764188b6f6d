"""PNG preview of a geometry image's normals (8-bit, ``(N + 1) / 2`` mapped to [0, 255])."""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from geometryimage.channels import split_channels

__all__ = ["normal_preview", "write_normal_preview"]


def _normals_of(image: Any) -> NDArray[np.float64]:
    if isinstance(image, Mapping):
        groups = split_channels(image["array"], image["channels"])
        if "normal" not in groups:
            raise ValueError(f"image has no N.X N.Y N.Z channels (channels: {', '.join(image['channels'])})")
        return np.asarray(groups["normal"], np.float64)
    a = np.asarray(image, np.float64)
    if a.ndim != 3 or (a.shape[2] != 3 and a.shape[2] < 6):
        raise ValueError(f"`image` must be (h, w, 3) normals, (h, w, C >= 6) P+N channels or a dict, got {a.shape}")
    return a if a.shape[2] == 3 else a[:, :, 3:6]


def normal_preview(image: Any) -> NDArray[np.uint8]:
    """8-bit RGB rendering of the normals: ``round((N + 1) / 2 · 255)``.

    Parameters
    ----------
    image : (h, w, 3) float normals, (h, w, C >= 6) array with ``N`` in channels 3-5, or a dict
        ``{"array": (h, w, C), "channels": [...]}`` (``meta["geometry_image"]``).

    Returns
    -------
    (h, w, 3) uint8
    """
    N = _normals_of(image)
    return np.clip(np.rint((N + 1.0) * 127.5), 0, 255).astype(np.uint8)


def write_normal_preview(image: Any, path: str | os.PathLike) -> str:
    """Write :func:`normal_preview` as an 8-bit PNG through OpenImageIO (atomically).

    Parameters
    ----------
    image : see :func:`normal_preview`
    path : str or PathLike
        Target ``.png`` file.

    Returns
    -------
    str
        The absolute path written.
    """
    import OpenImageIO as oiio

    from geometryimage.exr import write_image

    rgb = np.ascontiguousarray(normal_preview(image))
    spec = oiio.ImageSpec(rgb.shape[1], rgb.shape[0], 3, oiio.UINT8)
    return write_image(path, spec, rgb, "PNG")

"""Geometry images as OpenEXR files, through OpenImageIO.

Channels are named ``P.X P.Y P.Z N.X N.Y N.Z ...`` (see :mod:`geometryimage.sample`), stored as
float32 (default) or half, losslessly compressed (``zip`` default, ``zips``, ``zstd``, ``piz`` or ``none``).
Row 0 of the file is v = 1 (``docs/concepts/conventions.md``). EXR stores channels sorted by name;
the intended order is kept in the ``symsphere:channels`` header attribute and restored on read
(files without it get :func:`geometryimage.channels.canonical_channel_order`).

Metadata goes into header attributes named ``symsphere:<key>``: strings stay strings, numbers
numbers, sequences of numbers float vectors (``bbox``), anything else (dicts: ``params``,
``error``) a JSON string. :func:`read_exr` returns them decoded again.

Half images store positions relative to the bounding box (``P.X P.Y P.Z`` hold
``(P - position_offset) / position_scale``, both in the header; :mod:`geometryimage.precision`),
so their precision does not depend on the shape's scale or position; :func:`read_exr` returns the
stored values and ``geometry_image_read`` decodes them. Float images hold positions as they are.

Writes are atomic: a temporary file in the target folder, then ``os.replace``. File names that
are not UTF-8 reach OpenImageIO through a link (:func:`toolkit.native.native_path`).
The header's declared size is checked against the memory budget before pixels are read.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from geometryimage.channels import canonical_channel_order
from geometryimage.memory import check_read_memory
from toolkit.errors import MeshIOError, MissingDependencyError
from toolkit.io.jsonfile import json_value
from toolkit.native import native_path

__all__ = ["write_exr", "write_geometry_image", "read_exr", "COMPRESSIONS", "PREFIX"]

COMPRESSIONS = ("zip", "zips", "zstd", "piz", "none")
# Compressions that take a level (``name:level``).
_LEVELED = ("zip", "zips", "zstd")
PREFIX = "symsphere:"
_JSON_TAG = "json:"


def _oiio():
    try:
        import OpenImageIO as oiio
    except ImportError as exc:  # pragma: no cover - installed with the package
        raise MissingDependencyError(f"geometry image EXR I/O needs OpenImageIO: pip install OpenImageIO ({exc})") from None
    return oiio


def _encode(spec: Any, oiio: Any, key: str, value: Any) -> None:
    name = PREFIX + key
    if isinstance(value, bool):
        spec.attribute(name, int(value))
    elif isinstance(value, (int, np.integer)) and abs(int(value)) < 2**31:
        spec.attribute(name, int(value))
    elif isinstance(value, (float, np.floating)):
        spec.attribute(name, float(value))
    elif isinstance(value, str):
        spec.attribute(name, value)
    elif (
        isinstance(value, (list, tuple, np.ndarray))
        and len(value)
        and all(
            isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool)
            for x in np.asarray(value).ravel().tolist()
        )
        and np.asarray(value).ndim == 1
    ):
        vals = tuple(float(x) for x in value)
        spec.attribute(name, oiio.TypeDesc(f"float[{len(vals)}]"), vals)
    else:
        spec.attribute(name, _JSON_TAG + json.dumps(value, sort_keys=True, default=json_value))


def _decode(value: Any) -> Any:
    if isinstance(value, bytes):
        value = value.decode()
    if isinstance(value, str) and value.startswith(_JSON_TAG):
        return json.loads(value[len(_JSON_TAG) :])
    if isinstance(value, tuple):
        return list(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def write_exr(
    path: str | os.PathLike,
    array: NDArray[np.floating],
    channels: Sequence[str],
    *,
    metadata: Mapping[str, Any] | None = None,
    dtype: str = "float",
    compression: str = "zip",
    level: int | None = 1,
) -> str:
    """Write an (n, n, C) geometry image to an EXR file, atomically.

    Parameters
    ----------
    path : str or PathLike
        Target file (``.exr``); its folder must exist.
    array : (height, width, C) float
        The image, row 0 = v = 1.
    channels : sequence of C str
        Channel names (``P.X P.Y P.Z N.X N.Y N.Z ...``), stored in this order in
        ``symsphere:channels``.
    metadata : mapping, optional
        Header attributes, stored as ``symsphere:<key>`` (layout, octahedral_map, bbox,
        source_fingerprint, params, error ...).
    dtype : {'float', 'half'}, optional
        Pixel type. Default float32.
    compression : {'zip', 'zips', 'zstd', 'piz', 'none'}, optional
        Lossless compression: 'zip' (zlib per 16 scanlines, default), 'zips' (zlib per
        scanline), 'zstd' (Zstandard; readable only by OpenEXR 3.5 or newer, 2025),
        'piz' (wavelet), 'none'.
    level : int or None, optional
        Level 1-9 for 'zip' / 'zips' / 'zstd'; None = OpenEXR's default. Default 1.

    Notes
    -----
    Why 'zip' at level 1: float32 positions and normals sampled from a mesh are nearly
    incompressible for zlib, and zip at level 1 is the fastest compression every OpenEXR
    reader understands. 'zstd' gives much smaller files at about the same speed, but older
    readers (Blender, Nuke and OpenEXR < 3.5) cannot open it. Use ``dtype='half'`` for small
    files. ``benchmarks/gim.py`` prints the size and write time of every choice.

    Returns
    -------
    str
        The absolute path written.

    Raises
    ------
    ValueError
        Bad shapes, channel names, dtype or compression.
    MeshIOError
        OpenImageIO could not write the file.
    """
    oiio = _oiio()
    a = np.asarray(array)
    channels = [str(c) for c in channels]
    if a.ndim != 3 or a.shape[2] != len(channels):
        raise ValueError(f"`array` has shape {a.shape} but {len(channels)} channel names were given")
    if len(set(channels)) != len(channels) or any(not c or "," in c for c in channels):
        raise ValueError(f"channel names must be unique, non-empty and without commas: {channels}")
    if dtype not in ("float", "half"):
        raise ValueError(f"`dtype` must be 'float' or 'half', got {dtype!r}")
    if compression not in COMPRESSIONS:
        raise ValueError(f"`compression` must be one of {', '.join(COMPRESSIONS)}, got {compression!r}")
    if level is not None and (isinstance(level, bool) or not isinstance(level, (int, np.integer)) or not 1 <= int(level) <= 9):
        raise ValueError(f"`level` must be an integer 1-9 or None, got {level!r}")
    if not np.isfinite(a).all():
        raise ValueError(f"`array` has {int((~np.isfinite(a)).sum())} non-finite values")
    pixel = oiio.HALF if dtype == "half" else oiio.FLOAT
    data = np.ascontiguousarray(a, dtype=np.float16 if dtype == "half" else np.float32)
    height, width, nch = data.shape
    spec = oiio.ImageSpec(width, height, nch, pixel)
    spec.channelnames = tuple(channels)
    zipped = compression in _LEVELED and level is not None
    spec.attribute("compression", f"{compression}:{int(level)}" if zipped else compression)
    spec.attribute(PREFIX + "channels", ",".join(channels))
    for key, value in (metadata or {}).items():
        if key == "channels":
            raise ValueError("metadata key 'channels' is reserved")
        _encode(spec, oiio, str(key), value)

    return write_image(path, spec, data, "EXR")


def write_image(path: str | os.PathLike, spec: Any, pixels: np.ndarray, what: str) -> str:
    """Write ``pixels`` with OpenImageIO under ``spec`` atomically (temp file, then rename).

    Replaces an existing file (callers check ``force`` first); returns the absolute path.
    """
    from toolkit.io.atomic import atomic_path

    oiio = _oiio()
    path = os.path.abspath(os.fspath(path))
    with atomic_path(path, force=True) as tmp, native_path(tmp) as name:
        out = oiio.ImageOutput.create(name)
        if out is None:
            raise MeshIOError(f"{path}: OpenImageIO cannot create a {what} writer: {oiio.geterror()}")
        if not out.open(name, spec):
            raise MeshIOError(f"{path}: cannot open for writing: {out.geterror()}")
        ok = out.write_image(pixels)
        err = out.geterror()
        out.close()
        if not ok:
            raise MeshIOError(f"{path}: writing pixels failed: {err}")
    return path


def write_geometry_image(path: str, image: Mapping[str, Any], *, force: bool = False) -> str:
    """Write the ``meta["geometry_image"]`` record of a geometry-image mesh as an EXR file.

    The header is the record's (layout, map, bbox, error, params...) with ``params.path`` set to
    ``path``; pixel type and compression are the ones the image was made with.
    """
    from toolkit.io.atomic import check_output_path

    check_output_path(os.fspath(path), force)
    header = {k: v for k, v in image.items() if k not in ("array", "channels", "path", "stored_positions")}
    params = dict(header.get("params", {}), path=os.fspath(path))
    header["params"] = params
    dtype = params.get("pixel_type", "float")
    array = image["array"]
    if dtype == "half" and "position_scale" in header:  # P channels as stored: relative to the bbox
        from geometryimage.precision import encode_positions

        channels = list(image["channels"])
        p_idx = [channels.index(c) for c in ("P.X", "P.Y", "P.Z")]
        stored = image.get("stored_positions")
        if stored is None:
            stored = encode_positions(array[:, :, p_idx], header["position_offset"], header["position_scale"])
        array = np.array(array, np.float32)
        array[:, :, p_idx] = stored
    return write_exr(path, array, image["channels"], metadata=header, dtype=dtype, compression=params.get("compression", "zip"))


def read_exr(path: str | os.PathLike, *, backend: str = "oiio") -> tuple[NDArray[np.float32], list[str], dict[str, Any]]:
    """Read a geometry image EXR.

    Parameters
    ----------
    path : str or PathLike
    backend : {'oiio', 'openexr'}, optional
        OpenImageIO (default) or the ``OpenEXR`` Python package.

    Returns
    -------
    array : (height, width, C) float32
        Channels in their written order (``symsphere:channels``), or in
        :func:`~geometryimage.channels.canonical_channel_order` for foreign files.
    channels : list of C str
    metadata : dict
        The ``symsphere:*`` header attributes, decoded, without the prefix (``channels`` excluded).
        Also ``pixel_type`` ('float' or 'half') and ``compression``.

    Raises
    ------
    MeshIOError
        Missing or unreadable file.
    """
    from toolkit.io import regular_file

    path = regular_file(os.fspath(path))  # a pipe or device is never opened
    if backend == "oiio":
        names, planes, header, pixel, compression = _read_oiio(path)
    elif backend == "openexr":
        names, planes, header, pixel, compression = _read_openexr(path)
    else:
        raise ValueError(f"`backend` must be 'oiio' or 'openexr', got {backend!r}")
    stored = header.pop(PREFIX + "channels", None)
    stored = stored.decode() if isinstance(stored, bytes) else stored
    order = stored.split(",") if stored else canonical_channel_order(names)
    if sorted(order) != sorted(names):
        raise MeshIOError(f"{path}: header lists channels {order} but the file holds {names}")
    index = {c: k for k, c in enumerate(names)}
    array = np.stack([planes[index[c]] for c in order], axis=-1).astype(np.float32, copy=False)
    meta = {k[len(PREFIX) :]: _decode(v) for k, v in header.items() if k.startswith(PREFIX)}
    meta["pixel_type"] = pixel
    meta["compression"] = compression
    return np.ascontiguousarray(array), list(order), meta


def _read_oiio(path: str):
    with native_path(path) as name:
        return _read_oiio_name(path, name)


def _read_oiio_name(path: str, name: str):
    oiio = _oiio()
    inp = oiio.ImageInput.open(name)
    if inp is None:
        raise MeshIOError(f"{path}: cannot read: {oiio.geterror()}")
    try:
        spec = inp.spec()
        check_read_memory(path, spec.width, spec.height, spec.nchannels)  # the header's size, before the pixels
        data = inp.read_image(format="float")
        if data is None:
            raise MeshIOError(f"{path}: reading pixels failed: {inp.geterror()}")
        names = list(spec.channelnames)
        header = {a.name: a.value for a in spec.extra_attribs if a.name.startswith(PREFIX)}
        pixel = "half" if spec.format == oiio.HALF else "float"
        compression = str(spec.getattribute("compression") or "none")
    finally:
        inp.close()
    data = np.asarray(data, dtype=np.float32).reshape(spec.height, spec.width, spec.nchannels)
    return names, [data[:, :, k] for k in range(len(names))], header, pixel, compression


def _read_openexr(path: str):
    try:
        import OpenEXR
    except ImportError as exc:
        raise MissingDependencyError(f"reading EXR with backend 'openexr' needs OpenEXR: pip install OpenEXR ({exc})") from None
    with native_path(path) as name:
        return _read_openexr_name(path, name, OpenEXR)


def _read_openexr_name(path: str, name: str, OpenEXR):
    try:
        with OpenEXR.File(name, header_only=True) as f:  # the declared size, before the pixels
            head = f.header()
            lo, hi = (np.asarray(c, np.int64) for c in head["dataWindow"])
            n_channels = len(head.get("channels") or ())
    except (OSError, RuntimeError, KeyError, ValueError) as exc:
        raise MeshIOError(f"{path}: cannot read with OpenEXR: {exc}") from None
    check_read_memory(path, int(hi[0] - lo[0] + 1), int(hi[1] - lo[1] + 1), n_channels)
    try:
        with OpenEXR.File(name, separate_channels=True) as f:
            header = dict(f.header())
            chans = f.channels()
            names = list(chans)
            planes = [np.asarray(chans[c].pixels) for c in names]
    except (OSError, RuntimeError) as exc:
        raise MeshIOError(f"{path}: cannot read with OpenEXR: {exc}") from None
    pixel = "half" if planes and planes[0].dtype == np.float16 else "float"
    comp = header.get("compression")
    compression = str(comp).rsplit(".", 1)[-1].replace("_COMPRESSION", "").lower() if comp is not None else "none"
    header = {k: v for k, v in header.items() if k.startswith(PREFIX)}
    return names, planes, header, pixel, compression

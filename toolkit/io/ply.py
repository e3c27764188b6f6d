"""PLY reader and writer (ASCII and binary) that keep arbitrary per-vertex / per-face properties.

symsphere's own attributes (``sphere``, ``disk_uv``, ``half``, ...) travel through PLY as
properties named ``<attr>_<k>`` (``sphere_0, sphere_1, sphere_2``) or ``<attr>`` for
one-column ones. Standard properties map to ``x y z`` (positions), ``nx ny nz``
(``normal``) and ``red green blue [alpha]`` (``color``, stored as uchar 0-255 when the
colour came from a file as uchar, floats in [0, 1] in memory). pymeshlab cannot round-trip
arbitrary named properties, hence this module.
"""

from __future__ import annotations

import re
import sys

import numpy as np

from toolkit.errors import MeshIOError
from toolkit.mesh import Mesh

__all__ = ["read_ply", "write_ply"]

_TYPES = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}
_NAMES = {"i1": "char", "u1": "uchar", "i2": "short", "u2": "ushort", "i4": "int", "u4": "uint", "f4": "float", "f8": "double"}


def _parse_header(raw: bytes, path: str):
    end = raw.find(b"end_header")
    if not raw.startswith(b"ply") or end < 0:
        raise MeshIOError(f"{path}: not a PLY file (no 'ply' magic or no end_header)")
    nl = raw.find(b"\n", end)
    body_start = nl + 1 if nl >= 0 else len(raw)
    lines = raw[:end].decode("ascii", "replace").splitlines()
    fmt = None
    elements: list[dict] = []
    for number, line in enumerate(lines[1:], start=2):
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        where = f"{path}: header line {number}"
        if words[0] == "format" and len(words) >= 2:
            fmt = words[1]
        elif words[0] == "element":
            if len(words) != 3:
                raise MeshIOError(f"{where}: '{line.strip()[:60]}': must be 'element NAME COUNT'")
            if not words[2].isdigit():
                raise MeshIOError(f"{where}: element '{words[1]}' count = '{words[2][:40]}': must be a non-negative integer")
            elements.append({"name": words[1], "count": int(words[2]), "props": []})
        elif words[0] == "property":
            if not elements:
                raise MeshIOError(f"{where}: PLY property before any element")
            if len(words) >= 5 and words[1] == "list":
                if words[2] not in _TYPES or words[3] not in _TYPES:
                    raise MeshIOError(f"{where}: unknown PLY list type in '{line.strip()[:60]}'")
                elements[-1]["props"].append((words[4], "list", _TYPES[words[2]], _TYPES[words[3]]))
            elif len(words) == 3 and words[1] != "list":
                if words[1] not in _TYPES:
                    raise MeshIOError(f"{where}: unknown PLY type '{words[1][:40]}'")
                elements[-1]["props"].append((words[2], "scalar", _TYPES[words[1]], None))
            else:
                raise MeshIOError(
                    f"{where}: '{line.strip()[:60]}': must be 'property TYPE NAME' or 'property list COUNT_TYPE INDEX_TYPE NAME'"
                )
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise MeshIOError(f"{path}: unsupported PLY format '{fmt}'")
    return fmt, elements, body_start


def _truncated(path: str, element: dict, need: int, have: int, unit: str) -> MeshIOError:
    return MeshIOError(
        f"{path}: element '{element['name']}' declares {element['count']} records = at least {need} "
        f"{unit}, only {have} remain; the file is truncated or the count is wrong"
    )


def _ends_early(path: str, element: dict, record: int) -> MeshIOError:
    return MeshIOError(
        f"{path}: element '{element['name']}' record {record} of {element['count']} runs past the end "
        "of the file; it is truncated or a list length is wrong"
    )


def _read_binary(data: memoryview, offset: int, element: dict, endian: str, path: str):
    props = element["props"]
    count = element["count"]
    smallest = sum(np.dtype(t).itemsize for _, _, t, _ in props)  # a list record holds at least its count
    if count * smallest > len(data) - offset:
        raise _truncated(path, element, count * smallest, len(data) - offset, "bytes")
    if all(kind == "scalar" for _, kind, _, _ in props):
        dt = np.dtype([(name, endian + t) for name, _, t, _ in props])
        size = dt.itemsize * count
        arr = np.frombuffer(data, dt, count, offset)
        return {name: arr[name] for name, _, _, _ in props}, offset + size
    # Lists: fast path for the usual single list of constant length (triangles).
    if len(props) == 1 and props[0][1] == "list":
        name, _, ct, it = props[0]
        cdt, idt = np.dtype(endian + ct), np.dtype(endian + it)
        if count == 0:
            return {name: []}, offset
        first = int(np.frombuffer(data, cdt, 1, offset)[0])
        row = np.dtype([("n", cdt), ("v", idt, (max(first, 0),))])
        if first >= 0 and offset + row.itemsize * count <= len(data):
            arr = np.frombuffer(data, row, count, offset)
            if (arr["n"] == first).all():
                return {name: arr["v"].astype(np.int64)}, offset + row.itemsize * count
        out = []
        i = 0
        try:
            for i in range(count):
                n = int(np.frombuffer(data, cdt, 1, offset)[0])
                if n < 0:
                    raise MeshIOError(f"{path}: element '{element['name']}' record {i}: list length = {n}: must be >= 0")
                offset += cdt.itemsize
                out.append(np.frombuffer(data, idt, n, offset).astype(np.int64))
                offset += idt.itemsize * n
        except ValueError:  # numpy: "buffer is smaller than requested size"
            raise _ends_early(path, element, i) from None
        return {name: out}, offset
    columns: dict[str, list] = {name: [] for name, _, _, _ in props}
    i = 0
    try:
        for i in range(count):
            for name, kind, t, it in props:
                if kind == "scalar":
                    dt = np.dtype(endian + t)
                    columns[name].append(np.frombuffer(data, dt, 1, offset)[0])
                    offset += dt.itemsize
                else:
                    cdt, idt = np.dtype(endian + t), np.dtype(endian + it)
                    n = int(np.frombuffer(data, cdt, 1, offset)[0])
                    if n < 0:
                        raise MeshIOError(f"{path}: element '{element['name']}' record {i}: list length = {n}: must be >= 0")
                    offset += cdt.itemsize
                    columns[name].append(np.frombuffer(data, idt, n, offset).astype(np.int64))
                    offset += idt.itemsize * n
    except ValueError:
        raise _ends_early(path, element, i) from None
    return {k: (np.array(v) if props[i][1] == "scalar" else v) for i, (k, v) in enumerate(columns.items())}, offset


def _read_ascii(tokens: list[bytes], pos: int, element: dict, path: str):
    props = element["props"]
    count = element["count"]
    if count * len(props) > len(tokens) - pos:
        raise _truncated(path, element, count * len(props), len(tokens) - pos, "values")
    if all(kind == "scalar" for _, kind, _, _ in props):
        k = len(props)
        chunk = tokens[pos : pos + k * count]
        arr = np.array(chunk, dtype=np.float64).reshape(count, k) if count else np.zeros((0, k))
        return {name: arr[:, i].astype(t) for i, (name, _, t, _) in enumerate(props)}, pos + k * count
    columns: dict[str, list] = {name: [] for name, _, _, _ in props}
    for _ in range(count):
        for name, kind, _t, _ in props:
            if kind == "scalar":
                columns[name].append(float(tokens[pos]))
                pos += 1
            else:
                n = int(tokens[pos])
                if n < 0 or pos + 1 + n > len(tokens):
                    raise MeshIOError(
                        f"{path}: element '{element['name']}': list length = {n}: must be >= 0 and "
                        f"fit the {len(tokens) - pos - 1} values left; the file is truncated or malformed"
                    )
                columns[name].append(np.array(tokens[pos + 1 : pos + 1 + n], dtype=np.int64))
                pos += 1 + n
    return {k: (np.array(v) if props[i][1] == "scalar" else v) for i, (k, v) in enumerate(columns.items())}, pos


def _triangulate(lists) -> np.ndarray:
    if isinstance(lists, np.ndarray):
        if lists.shape[1] == 3:
            return lists
        n = lists.shape[1]
        return np.concatenate([lists[:, [0, i, i + 1]] for i in range(1, n - 1)])
    tris = []
    for poly in lists:
        for i in range(1, len(poly) - 1):
            tris.append((poly[0], poly[i], poly[i + 1]))
    return np.array(tris, np.int64).reshape(-1, 3)


def read_ply(path: str, raw: bytes | None = None) -> Mesh:
    """Read a PLY file (``raw``: its bytes, when already read); polygons are fan-triangulated."""
    if raw is None:
        with open(path, "rb") as fh:
            raw = fh.read()
    fmt, elements, body = _parse_header(raw, path)
    values: dict[str, dict] = {}
    el = {"name": "?"}
    try:
        if fmt == "ascii":
            tokens = raw[body:].split()
            pos = 0
            for el in elements:
                values[el["name"]], pos = _read_ascii(tokens, pos, el, path)
        else:
            endian = "<" if fmt == "binary_little_endian" else ">"
            data = memoryview(raw)
            offset = body
            for el in elements:
                values[el["name"]], offset = _read_binary(data, offset, el, endian, path)
    except OverflowError:
        raise MeshIOError(f"{path}: element '{el['name']}': a value is too large for its PLY type") from None
    except (ValueError, IndexError) as exc:  # a word that is no number, a record cut short
        raise MeshIOError(f"{path}: element '{el['name']}': malformed PLY data ({exc})") from None
    vert = values.get("vertex")
    if vert is None or not all(k in vert for k in "xyz"):
        raise MeshIOError(f"{path}: PLY has no vertex element with x, y, z")
    vertices = np.stack([vert["x"], vert["y"], vert["z"]], axis=1).astype(np.float64)
    faces = np.zeros((0, 3), np.int64)
    face_attrs: dict[str, np.ndarray] = {}
    if "face" in values:
        fv = values["face"]
        key = "vertex_indices" if "vertex_indices" in fv else ("vertex_index" if "vertex_index" in fv else None)
        if key is None:
            raise MeshIOError(f"{path}: PLY face element has no vertex_indices list")
        lists = fv[key]
        _check_faces(lists, len(vertices), path)
        faces = _triangulate(lists)
        if len(faces) == len(lists):
            face_attrs = _group({k: v for k, v in fv.items() if k != key})
            uv = face_attrs.get("wedge_uv")
            if uv is not None and uv.ndim == 2 and uv.shape[1] == 6:
                face_attrs["wedge_uv"] = uv.reshape(-1, 3, 2)  # per-corner UVs, written flat
    vertex_attrs = _group({k: v for k, v in vert.items() if k not in "xyz"})
    return Mesh(vertices, faces, vertex_attrs, face_attrs)


def _check_faces(lists, n_vertices: int, path: str) -> None:
    """Every face needs >= 3 corners, each an index in ``0..n_vertices-1``; name the first bad face and the count."""
    if isinstance(lists, np.ndarray):
        sizes = np.full(len(lists), lists.shape[1] if lists.ndim == 2 else 0)
        flat = lists.ravel()
    else:
        sizes = np.array([len(p) for p in lists], np.int64)
        flat = np.concatenate(lists) if len(lists) else np.zeros(0, np.int64)
    n = len(sizes)
    short = np.flatnonzero(sizes < 3)
    if len(short):
        i = int(short[0])
        raise MeshIOError(
            f"{path}: face {i} has {int(sizes[i])} vertex indices, needs at least 3; {len(short)} of "
            f"{n} faces {'is' if len(short) == 1 else 'are'} short"
        )
    bad = (flat < 0) | (flat >= n_vertices)
    if bad.any():
        face = np.repeat(np.arange(n), sizes)[bad]
        c = int(np.flatnonzero(bad)[0])
        n_bad = len(np.unique(face))
        raise MeshIOError(
            f"{path}: face {int(face[0])} vertex index = {int(flat[c])}: must be in 0..{n_vertices - 1}; "
            f"{n_bad} of {n} faces {'has' if n_bad == 1 else 'have'} bad indices"
        )


def _group(columns: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Gather ``name_0, name_1, ...`` columns into (n, k) attributes; map standard names."""
    out: dict[str, np.ndarray] = {}
    cols = dict(columns)
    if all(k in cols for k in ("nx", "ny", "nz")):
        out["normal"] = np.stack([cols.pop("nx"), cols.pop("ny"), cols.pop("nz")], 1).astype(np.float64)
    if all(k in cols for k in ("red", "green", "blue")):
        chans = [cols.pop("red"), cols.pop("green"), cols.pop("blue")] + ([cols.pop("alpha")] if "alpha" in cols else [])
        rgb = np.stack(chans, 1)
        out["color"] = rgb.astype(np.float64) / 255.0 if rgb.dtype.kind in "ui" else rgb.astype(np.float64)
    groups: dict[str, dict[int, np.ndarray]] = {}
    for name, col in cols.items():
        m = re.fullmatch(r"(.+)_(\d+)", name)
        if m:
            groups.setdefault(m.group(1), {})[int(m.group(2))] = col
        else:
            out[name] = np.asarray(col)
    for base, parts in groups.items():
        if sorted(parts) == list(range(len(parts))) and base not in out:
            out[base] = np.stack([parts[i] for i in range(len(parts))], 1)
        else:
            for i, col in parts.items():
                out[f"{base}_{i}"] = np.asarray(col)
    return out


def _columns(attrs) -> list[tuple[str, np.ndarray]]:
    cols: list[tuple[str, np.ndarray]] = []
    for name in attrs:
        arr = np.asarray(attrs[name])
        if arr.dtype == bool:
            arr = arr.astype(np.uint8)
        if arr.ndim == 3 and name == "wedge_uv":
            arr = arr.reshape(len(arr), -1)  # per-corner UVs as wedge_uv_0..5 (corner k: u = 2k, v = 2k + 1)
        if arr.dtype.kind not in "uif" or arr.ndim > 2:
            continue
        if arr.dtype.str[1:] not in _NAMES:
            arr = arr.astype(np.float64 if arr.dtype.kind == "f" else np.int32)
        if name == "normal" and arr.ndim == 2 and arr.shape[1] == 3:
            cols += [("nx", arr[:, 0]), ("ny", arr[:, 1]), ("nz", arr[:, 2])]
        elif name == "color" and arr.ndim == 2 and arr.shape[1] in (3, 4):
            u8 = np.clip(np.round(arr * 255.0), 0, 255).astype(np.uint8) if arr.dtype.kind == "f" else arr.astype(np.uint8)
            for i, ch in enumerate(("red", "green", "blue", "alpha")[: arr.shape[1]]):
                cols.append((ch, u8[:, i]))
        elif arr.ndim == 1:
            cols.append((name, arr))
        else:
            cols += [(f"{name}_{i}", arr[:, i]) for i in range(arr.shape[1])]
    return cols


def write_ply(mesh: Mesh, path: str, *, binary: bool = True, comments: tuple[str, ...] = ()) -> None:
    """Write ``mesh`` with all numeric vertex and face attributes as PLY properties."""
    endian = "<"
    vcols = [("x", mesh.vertices[:, 0]), ("y", mesh.vertices[:, 1]), ("z", mesh.vertices[:, 2])]
    vcols += _columns(mesh.vertex_attrs)
    fcols = _columns(mesh.face_attrs)
    fmt = ("binary_little_endian" if sys.byteorder == "little" else "binary_big_endian") if binary else "ascii"
    if binary:
        fmt = "binary_little_endian"
    header = ["ply", f"format {fmt} 1.0", "comment written by symsphere"]
    header += [f"comment {c}" for c in comments]
    header.append(f"element vertex {mesh.n_vertices}")
    header += [f"property {_NAMES[c.dtype.str[1:]]} {n}" for n, c in vcols]
    header.append(f"element face {mesh.n_faces}")
    header.append("property list uchar int vertex_indices")
    header += [f"property {_NAMES[c.dtype.str[1:]]} {n}" for n, c in fcols]
    header.append("end_header")
    with open(path, "wb") as fh:
        fh.write(("\n".join(header) + "\n").encode("ascii"))
        if binary:
            vdt = np.dtype([(n, endian + c.dtype.str[1:]) for n, c in vcols])
            varr = np.empty(mesh.n_vertices, vdt)
            for n, c in vcols:
                varr[n] = c
            fh.write(varr.tobytes())
            fdt = np.dtype([("n", "u1"), ("v", endian + "i4", (3,))] + [(n, endian + c.dtype.str[1:]) for n, c in fcols])
            farr = np.empty(mesh.n_faces, fdt)
            farr["n"] = 3
            farr["v"] = mesh.faces
            for n, c in fcols:
                farr[n] = c
            fh.write(farr.tobytes())
        else:
            vt = np.column_stack([c.astype(np.float64) for _, c in vcols]) if mesh.n_vertices else np.zeros((0, len(vcols)))
            lines = [
                " ".join(repr(float(x)) if vcols[i][1].dtype.kind == "f" else str(int(x)) for i, x in enumerate(row))
                for row in vt
            ]
            fh.write(("\n".join(lines) + ("\n" if lines else "")).encode("ascii"))
            flines = []
            for j, tri in enumerate(mesh.faces):
                extra = " ".join(str(c[j]) for _, c in fcols)
                flines.append(f"3 {tri[0]} {tri[1]} {tri[2]}" + (f" {extra}" if extra else ""))
            fh.write(("\n".join(flines) + ("\n" if flines else "")).encode("ascii"))

"""Content-addressed cache of node results (Hamilton's key, with an explicit filter version).

Key = sha256 of (filter id, filter version, symsphere version, canonical resolved params,
input mesh fingerprints and metadata). Readers, writers and filters that write files are never cached.
Results live in memory (a small LRU) and, when a folder is given, on disk as plain data only,
so reading a cache folder can never run code (a pickle would run whatever it was given).

On-disk layout, one folder per entry, made visible by a single rename::

    DIR/<key[:2]>/<key>/
        arrays.npz   every array: vertices, faces, attributes, arrays found in meta or report
        data.json    the outputs' structure, attribute names and kinds, meta and report
        entry.json   {"format", "version", "key", "files": {"arrays.npz": sha256, "data.json": sha256}}

``arrays.npz`` is written and read with ``allow_pickle=False``. ``data.json`` holds plain JSON;
a value JSON cannot hold exactly is a small tagged object ``{"__cache__": tag, ...}`` (an array
in ``arrays.npz``, a NumPy scalar, a tuple, a percentage, a dict with non-string keys). A read
checks the recorded key and both hashes before decoding, so a corrupt, truncated, foreign or
tampered entry is ignored with a :class:`CacheWarning` and the node is recomputed.

Hashes only show that the files agree with the manifest, which whoever rewrote them may have
rewritten too; so before anything is decompressed the arrays' declared sizes (the zip's and
each ``.npy`` header's) are checked against the file, and a decoded result is checked again
where it is trusted (:func:`check_result`: a sphere map must have the flips its report
claims and cover the sphere once, a filter that keeps the mesh must return the input's
vertices and faces, a remesh must be the closed genus-0 mesh its report describes).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import shutil
import tempfile
import uuid
import warnings
import zipfile
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import numpy as np

from toolkit import __version__
from toolkit.io.jsonfile import json_value
from toolkit.mesh import Mesh
from toolkit.params import Pct

__all__ = ["Cache", "CacheWarning", "cache_key", "cacheable", "check_result"]

FORMAT = "symsphere-cache"
VERSION = 1
MANIFEST = "entry.json"
ARRAYS = "arrays.npz"
DATA = "data.json"
TAG = "__cache__"


class CacheWarning(UserWarning):
    """A cache entry on disk was unusable (or could not be written); the node is recomputed."""


def cacheable(spec: Any) -> bool:
    return spec.category != "io" and not spec.sink and not spec.writes and bool(spec.inputs)


def cache_key(spec: Any, resolved: dict[str, Any], inputs: list[Mesh]) -> str:
    """The key of a node's result: its filter, versions, resolved params and every input's arrays
    *and* metadata (filters read metadata too: a symmetry plane, a seam loop), and the contents
    of the files its existing-file parameters name (a landmark list edited in place is a new input)."""
    fields = {
        "filter": spec.id,
        "version": spec.version,
        "symsphere": __version__,
        "params": resolved,
        "inputs": [[m.fingerprint, m.meta] for m in inputs],
    }
    read = [q.name for q in spec.params if getattr(q, "must_exist", False) and resolved.get(q.name)]
    if read:
        fields["files"] = {name: _file_digest(resolved[name]) for name in read}
    payload = json.dumps(fields, sort_keys=True, default=json_value)
    return hashlib.sha256(payload.encode()).hexdigest()


def _file_digest(path: str) -> str:
    """sha256 of a file's bytes ("" if it cannot be read: the filter then reports why)."""
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                digest.update(block)
    except OSError:
        return ""
    return digest.hexdigest()


class _Unstorable(Exception):
    """A value has no exact plain-data form; its node is then kept in memory only."""


class _BadEntry(ValueError):
    """An entry on disk failed a check; the message says which."""


# ------------------------------------------------------------------ encoding
class _Encoder:
    """Turns ``(outputs, report)`` into JSON-able data plus a name -> array table."""

    def __init__(self) -> None:
        self.arrays: dict[str, np.ndarray] = {}

    def array(self, arr: Any) -> str:
        if type(arr) is not np.ndarray:
            raise _Unstorable(f"{type(arr).__name__} is not a plain ndarray")
        if arr.dtype.hasobject:
            raise _Unstorable(f"array of dtype {arr.dtype} holds Python objects")
        name = f"a{len(self.arrays)}"
        self.arrays[name] = arr
        return name

    def value(self, v: Any) -> Any:
        t = type(v)
        if v is None or t in (bool, int, float, str):
            return v
        if t is list:
            return [self.value(x) for x in v]
        if t is tuple:
            return {TAG: "tuple", "items": [self.value(x) for x in v]}
        if t is dict:
            if all(type(k) is str for k in v) and TAG not in v:
                return {k: self.value(x) for k, x in v.items()}
            return {TAG: "dict", "items": [[self.value(k), self.value(x)] for k, x in v.items()]}
        if t is np.ndarray:
            return {TAG: "array", "name": self.array(v), "writeable": bool(v.flags.writeable)}
        if isinstance(v, np.generic) and not v.dtype.hasobject:
            return {TAG: "scalar", "name": self.array(np.asarray(v))}
        if t is Pct:
            return {TAG: "pct", "value": self.value(v.value)}
        raise _Unstorable(f"a {t.__module__}.{t.__qualname__} value has no plain-data form")

    def mesh(self, port: str | None, m: Any) -> dict[str, Any]:
        if type(m) is not Mesh:
            raise _Unstorable(f"output {port!r} is a {type(m).__name__}, not a Mesh")
        return {
            "port": port,
            "vertices": self.array(m.vertices),
            "faces": self.array(m.faces),
            "vertex_attrs": [[name, self.array(m.vertex_attrs[name])] for name in m.vertex_attrs],
            "face_attrs": [[name, self.array(m.face_attrs[name])] for name in m.face_attrs],
            "meta": self.value(m.meta),
        }


def _encode(value: Any) -> tuple[bytes, bytes]:
    """``(data.json bytes, arrays.npz bytes)`` of ``(outputs, report)``; raises :class:`_Unstorable`."""
    if type(value) is not tuple or len(value) != 2:
        raise _Unstorable("a cached value is (outputs, report)")
    out, report = value
    enc = _Encoder()
    if type(out) is dict:
        if not all(type(port) is str for port in out):
            raise _Unstorable("output ports must be strings")
        outputs = {"single": False, "meshes": [enc.mesh(port, m) for port, m in out.items()]}
    else:
        outputs = {"single": True, "meshes": [enc.mesh(None, out)]}
    data = {"outputs": outputs, "report": enc.value(report)}
    text = json.dumps(data, separators=(",", ":")).encode("ascii")
    buf = io.BytesIO()
    np.savez(buf, allow_pickle=False, **enc.arrays)
    return text, buf.getvalue()


class _Decoder:
    """The inverse of :class:`_Encoder` over an open npz; every malformed piece raises."""

    def __init__(self, npz: Any) -> None:
        self.npz = npz
        self.members = set(npz.files)

    def array(self, name: Any) -> np.ndarray:
        if type(name) is not str or name not in self.members:
            raise _BadEntry(f"{DATA} names array {name!r}, which {ARRAYS} lacks")
        return self.npz[name]

    def value(self, v: Any) -> Any:
        if v is None or type(v) in (bool, int, float, str):
            return v
        if type(v) is list:
            return [self.value(x) for x in v]
        if type(v) is not dict:
            raise _BadEntry(f"{DATA} holds a {type(v).__name__}")
        if TAG not in v:
            return {k: self.value(x) for k, x in v.items()}
        tag = v[TAG]
        if tag == "tuple":
            return tuple(self.value(x) for x in v["items"])
        if tag == "dict":
            return {self.value(k): self.value(x) for k, x in v["items"]}
        if tag == "array":
            arr = self.array(v["name"])
            if not v["writeable"]:
                arr.setflags(write=False)
            return arr
        if tag == "scalar":
            arr = self.array(v["name"])
            if arr.ndim != 0:
                raise _BadEntry(f"{DATA}: scalar {v['name']!r} has shape {arr.shape}")
            return arr[()]
        if tag == "pct":
            return Pct(self.value(v["value"]))
        raise _BadEntry(f"{DATA}: unknown tag {tag!r}")

    def mesh(self, d: dict[str, Any]) -> Mesh:
        vattrs = {name: self.array(ref) for name, ref in d["vertex_attrs"]}
        fattrs = {name: self.array(ref) for name, ref in d["face_attrs"]}
        vertices, faces = self.array(d["vertices"]), self.array(d["faces"])
        if vertices.dtype != np.float64 or faces.dtype != np.int64:
            raise _BadEntry(f"vertices {vertices.dtype} / faces {faces.dtype}, expected float64 / int64")
        meta = self.value(d["meta"])
        if type(meta) is not dict:
            raise _BadEntry(f"{DATA}: meta is a {type(meta).__name__}")
        return Mesh(vertices, faces, vattrs, fattrs, meta)


def _check_arrays(npz_bytes: bytes) -> None:
    """Refuse an ``arrays.npz`` whose arrays declare more bytes than the file holds, before decompressing.

    The cache writes its arrays uncompressed (``np.savez``), so the members' declared sizes
    add up to less than the file; a member that declares more (a small deflated entry of a
    huge array) is refused here, from the zip directory and the ``.npy`` headers alone, as is
    a header whose shape does not fill its member exactly (numpy allocates the header's shape
    before reading). Reading a header decompresses only its first bytes.
    """
    try:
        zf = zipfile.ZipFile(io.BytesIO(npz_bytes))
    except (zipfile.BadZipFile, ValueError) as exc:
        raise _BadEntry(f"{ARRAYS} is not an npz archive ({exc})") from None
    with zf:
        members = zf.infolist()
        declared = sum(m.file_size for m in members)
        if declared > len(npz_bytes):
            raise _BadEntry(
                f"{ARRAYS} declares {declared} bytes of arrays in a {len(npz_bytes)}-byte file; "
                "this cache writes arrays uncompressed"
            )
        for m in members:
            try:
                with zf.open(m) as fh:
                    version = np.lib.format.read_magic(fh)
                    read_header = (
                        np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
                    )
                    shape, _, dtype = read_header(fh, max_header_size=10_000)
                    offset = fh.tell()
            except (zipfile.BadZipFile, ValueError, NotImplementedError, EOFError) as exc:
                raise _BadEntry(f"{ARRAYS}: {m.filename} is not a .npy array ({exc})") from None
            if dtype.hasobject:
                raise _BadEntry(f"{ARRAYS}: {m.filename} holds Python objects ({dtype})")
            size = int(np.prod(shape, dtype=object)) * dtype.itemsize
            if offset + size != m.file_size:
                raise _BadEntry(
                    f"{ARRAYS}: {m.filename} declares shape {tuple(shape)} of {dtype} = {size} bytes, "
                    f"its member holds {m.file_size - offset}"
                )


def _entry_file(folder: str, name: str) -> bytes:
    """The bytes of the entry file ``name``: a regular file only (a pipe is never opened, a device
    never read) whose size fits the memory budget, checked before reading."""
    import stat

    from toolkit.budget import memory_budget

    path = os.path.join(folder, name)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise _BadEntry(f"{name} is missing") from None
    if not stat.S_ISREG(st.st_mode):
        raise _BadEntry(f"{name} is not a regular file (a folder, pipe, socket or device)")
    budget, source = memory_budget()
    if st.st_size > budget:
        raise _BadEntry(f"{name} holds {st.st_size} bytes, over the memory budget {budget} ({source})")
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    with os.fdopen(fd, "rb") as fh:
        if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):  # swapped for a pipe after the check
            raise _BadEntry(f"{name} is not a regular file")
        return fh.read(st.st_size + 1)


def _decode(text: bytes, npz_bytes: bytes) -> tuple[Any, dict[str, Any]]:
    _check_arrays(npz_bytes)
    data = json.loads(text.decode("utf-8"))
    with np.load(io.BytesIO(npz_bytes), allow_pickle=False) as npz:
        dec = _Decoder(npz)
        outputs = data["outputs"]
        meshes = [(d["port"], dec.mesh(d)) for d in outputs["meshes"]]
        report = dec.value(data["report"])
    if type(report) is not dict:
        raise _BadEntry(f"{DATA}: report is a {type(report).__name__}")
    if outputs["single"] is True:
        if len(meshes) != 1:
            raise _BadEntry(f"{DATA}: one output expected, found {len(meshes)}")
        return meshes[0][1], report
    ports = {port: m for port, m in meshes}
    if len(ports) != len(meshes) or not all(type(p) is str for p in ports):
        raise _BadEntry(f"{DATA}: output ports are not distinct names")
    return ports, report


# ------------------------------------------------------------ result checks
# Categories whose filters add attributes to their input and keep its vertices and faces.
KEEPS_MESH = ("parameterization", "symmetry", "validation")
# How far a sphere map's recomputed solid-angle ratio may be from the one its report states.
RATIO_TOLERANCE = 1e-9


def _claimed(report: dict[str, Any], name: str) -> Any:
    """``report[name]``, else ``report["final"][name]`` (where a pipeline states its final map), else None."""
    if name in report:
        return report[name]
    final = report.get("final")
    return final.get(name) if type(final) is dict else None


def _check_sphere(sphere: np.ndarray, m: Mesh, report: dict[str, Any], port: str) -> None:
    from toolkit.measures import solid_angle_ratio
    from toolkit.triangles import flipped_faces
    from toolkit.validate import COVER_TOLERANCE, UNIT_TOLERANCE

    s = np.asarray(sphere)
    if s.shape != (m.n_vertices, 3) or s.dtype != np.float64 or not np.isfinite(s).all():
        raise _BadEntry(f"{port}: sphere is not a finite ({m.n_vertices}, 3) float64 array")
    off = int((~(np.abs(np.linalg.norm(s, axis=1) - 1.0) <= UNIT_TOLERANCE)).sum())
    if off:
        raise _BadEntry(f"{port}: {off} sphere points are off the unit sphere")
    flips = int(flipped_faces(s, m.faces).sum())
    claimed = _claimed(report, "flips")
    expected = claimed if type(claimed) is int else 0
    if flips != expected:
        raise _BadEntry(f"{port}: {flips} of {m.n_faces} faces flipped on the sphere, the report says {expected}")
    ratio = solid_angle_ratio(s, m.faces)
    if flips == 0 and not abs(ratio - 1.0) <= COVER_TOLERANCE:
        raise _BadEntry(f"{port}: the sphere's solid angles add up to {ratio:.6g} x 4π, not 4π")
    stated = _claimed(report, "solid_angle_ratio")
    if type(stated) is float and not abs(stated - ratio) <= RATIO_TOLERANCE:
        raise _BadEntry(f"{port}: solid angle ratio {ratio:.12g}, the report says {stated:.12g}")


def _check_halves(m: Mesh, port: str) -> None:
    """A split's attributes agree: a vertex is on the ``seam`` exactly when its faces lie in both
    ``half`` values, and any other vertex has its faces' half."""
    face_half = np.asarray(m.face_attrs["half"]).reshape(m.n_faces)
    seam = np.asarray(m.vertex_attrs["seam"]).reshape(m.n_vertices)
    if not (np.isin(face_half, (0, 1)).all() and np.isin(seam, (0, 1)).all()):
        raise _BadEntry(f"{port}: 'half' or 'seam' holds values other than 0 and 1")
    corners = m.faces.ravel()
    total = np.bincount(corners, minlength=m.n_vertices)
    ones = np.bincount(corners, weights=np.repeat(face_half == 1, 3), minlength=m.n_vertices)
    both = (ones > 0) & (ones < total)
    wrong = int((both != (seam != 0)).sum())
    if "half" in m.vertex_attrs:
        vertex_half = np.asarray(m.vertex_attrs["half"]).reshape(m.n_vertices)
        wrong += int((~both & (total > 0) & (vertex_half != (ones == total))).sum())
    if wrong:
        raise _BadEntry(f"{port}: {wrong} vertices whose 'seam' or 'half' disagrees with their faces' halves")


def check_result(spec: Any, inputs: list[Mesh], value: Any) -> None:
    """Raise ValueError unless ``value = (outputs, report)`` read back for ``spec`` on ``inputs`` holds
    what the filter guarantees and its report states.

    Checks of what a consumer trusts without looking, each cheaper than the filter: finite
    positions; a ``sphere`` attribute on the unit sphere with exactly the flipped faces the
    report states (0 when it states none) and, flip-free, a total solid angle of 4π (and the
    ratio the report states); a split's ``seam`` and ``half`` attributes that agree with each
    other; for a filter that keeps its input mesh (:data:`KEEPS_MESH`),
    the input's vertices and faces; for a remesh, the face and vertex counts, the Hausdorff
    distance to the input (measured again) and ``error_met`` of its report and, when its
    report says it is closed genus 0, no problem :func:`toolkit.validate.mesh_problems`
    finds (nor any when a report lists no ``problems``, as ``mesh_check`` and
    ``mesh_repair`` do).
    """
    from toolkit.validate import mesh_problems

    out, report = value
    meshes = out if type(out) is dict else {spec.outputs[0].name: out}
    if sorted(meshes) != sorted(port.name for port in spec.outputs):
        raise _BadEntry(f"output ports {sorted(meshes)}, the filter declares {[p.name for p in spec.outputs]}")
    for port, m in meshes.items():
        if not np.isfinite(m.vertices).all():
            raise _BadEntry(f"{port}: non-finite vertex positions")
        if "sphere" in m.vertex_attrs:
            _check_sphere(m.vertex_attrs["sphere"], m, report, port)
        if "half" in m.face_attrs and "seam" in m.vertex_attrs:
            _check_halves(m, port)
        if spec.category in KEEPS_MESH and inputs:
            if not (np.array_equal(m.vertices, inputs[0].vertices) and np.array_equal(m.faces, inputs[0].faces)):
                raise _BadEntry(f"{port}: vertices or faces differ from the input's, which this filter keeps")
        if report.get("problems") == [] and mesh_problems(Mesh(m.vertices, m.faces))[1]:
            # mesh_check and mesh_repair state the problems they found; none must mean none
            raise _BadEntry(f"{port}: the report finds no problem, the mesh has {mesh_problems(Mesh(m.vertices, m.faces))[1][0]}")
        if spec.category == "remeshing":
            for name, have in (("faces", m.n_faces), ("vertices", m.n_vertices)):
                if type(report.get(name)) is int and report[name] != have:
                    raise _BadEntry(f"{port}: {have} {name}, the report says {report[name]}")
            claimed = report.get("hausdorff")
            if type(claimed) is float and inputs:
                # the remesh filters measure with hausdorff's defaults, the adaptive one keeping the
                # cells above its error: the same call gives the same bits
                from toolkit.distance import hausdorff

                error = report.get("error")
                kw = {"return_samples": True, "cells_above": error} if type(error) is float else {}
                again = hausdorff(inputs[0].vertices, inputs[0].faces, m.vertices, m.faces, **kw)
                again = (again[0] if kw else again)["hausdorff"]
                if not abs(again - claimed) <= 1e-9 * max(abs(claimed), 1e-300):
                    raise _BadEntry(f"{port}: Hausdorff distance {again:.9g} to the input, the report says {claimed:.9g}")
                if type(error) is float and report.get("error_met") is not (claimed <= error):
                    raise _BadEntry(
                        f"{port}: error_met = {report.get('error_met')} for Hausdorff {claimed:.6g} and error {error:.6g}"
                    )
            validation = report.get("validation")
            if type(validation) is dict and validation.get("closed_genus0") is True:
                found = mesh_problems(Mesh(m.vertices, m.faces))[1]
                if found:
                    raise _BadEntry(f"{port}: the report says closed genus 0, the mesh has {found[0]}")


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _remove(path: str) -> None:
    """Delete a file, symlink or folder tree, ignoring what is already gone."""
    try:
        if os.path.islink(path) or not os.path.isdir(path):
            os.unlink(path)
        else:
            shutil.rmtree(path, ignore_errors=True)
    except FileNotFoundError:
        pass


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# --------------------------------------------------------------------- cache
class Cache:
    """``get(key)`` / ``put(key, (outputs, report))``; ``folder=None`` keeps results in memory only.

    A result whose report or meta holds a value with no exact plain-data form (any object other
    than None, bool, int, float, str, list, tuple, dict, a plain non-object ndarray or NumPy
    scalar, or a percentage) is kept in memory only: that node is not cached on disk, since
    storing it would need pickle. ``get`` never raises on a bad entry; it warns and misses.
    """

    def __init__(self, folder: str | None = None, max_items: int = 16) -> None:
        if folder:
            from toolkit.io.paths import check_cache_folder

            check_cache_folder("cache", os.fspath(folder), ())
        self.folder = folder
        self.max_items = max_items
        self._memory: OrderedDict[str, Any] = OrderedDict()
        self.hits = 0
        self.misses = 0

    def _entry(self, key: str) -> str:
        return os.path.join(self.folder or "", key[:2], key)

    def get(self, key: str, verify: Callable[[Any], None] | None = None) -> Any | None:
        """The result stored under ``key``, or None.

        A result read from disk must also pass ``verify(value)`` (which raises on a result that
        is not what the filter would have returned); one that fails is ignored with a
        :class:`CacheWarning` saying why, like any other bad entry.
        """
        if key in self._memory:
            self._memory.move_to_end(key)
            self.hits += 1
            return self._memory[key]
        if self.folder:
            value = self._read(key, verify)
            if value is not None:
                self._remember(key, value)
                self.hits += 1
                return value
        self.misses += 1
        return None

    def put(self, key: str, value: Any) -> None:
        self._remember(key, value)
        if not self.folder:
            return
        try:
            text, npz_bytes = _encode(value)
        except (_Unstorable, RecursionError):  # RecursionError: a value that contains itself
            return
        try:
            self._write(key, {ARRAYS: npz_bytes, DATA: text})
        except OSError as exc:
            self._warn(self._entry(key), f"not written: {type(exc).__name__}: {exc}", 2)

    # ------------------------------------------------------------------ disk
    @staticmethod
    def _warn(path: str, why: str, stacklevel: int) -> None:
        why = " ".join(str(why).split())  # one line, whatever the exception said
        why = why.replace(".;", ";")
        warnings.warn(f"cache entry {path}: {why}", CacheWarning, stacklevel=stacklevel + 1)

    def _read(self, key: str, verify: Callable[[Any], None] | None = None) -> Any | None:
        """The verified entry of ``key``, or None (with a warning when one exists but is bad)."""
        path = self._entry(key)
        if not os.path.lexists(path):
            return None
        try:
            value = self._load(path, key)
            if verify is not None:
                verify(value)
            return value
        except Exception as exc:  # a bad entry is a miss, whatever is wrong with it
            why = str(exc) if isinstance(exc, _BadEntry) else f"{type(exc).__name__}: {exc}"
            self._warn(path, f"{why}; ignored, recomputing", 3)
            return None

    @staticmethod
    def _load(path: str, key: str) -> Any:
        if os.path.islink(path) or not os.path.isdir(path):
            raise _BadEntry("not an entry folder")
        try:
            manifest = json.loads(_entry_file(path, MANIFEST).decode("utf-8"))
        except ValueError as exc:
            raise _BadEntry(f"{MANIFEST} is not JSON ({exc})") from None
        if type(manifest) is not dict or manifest.get("format") != FORMAT or manifest.get("version") != VERSION:
            raise _BadEntry(f"{MANIFEST} is not a {FORMAT} v{VERSION} manifest")
        if manifest.get("key") != key:
            raise _BadEntry(f"foreign entry: it records key {manifest.get('key')!r}")
        files = manifest.get("files")
        if type(files) is not dict or set(files) != {ARRAYS, DATA}:
            raise _BadEntry(f"{MANIFEST} must list exactly {ARRAYS} and {DATA}")
        payload: dict[str, bytes] = {}
        for name in (ARRAYS, DATA):
            payload[name] = _entry_file(path, name)
            if _sha256(payload[name]) != files[name]:
                raise _BadEntry(f"{name}: sha256 does not match {MANIFEST}")
        # decode the bytes that were hashed, never the file again
        return _decode(payload[DATA], payload[ARRAYS])

    def _write(self, key: str, files: dict[str, bytes]) -> None:
        """Write the entry into a temporary folder, then rename it into place in one step."""
        final = self._entry(key)
        parent = os.path.dirname(final)
        os.makedirs(parent, exist_ok=True)
        tmp = tempfile.mkdtemp(prefix=f".{key}.", suffix=".tmp", dir=parent)
        try:
            os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp creates 0700; give the folder the usual mode
            manifest = {
                "format": FORMAT,
                "version": VERSION,
                "key": key,
                "files": {name: _sha256(data) for name, data in files.items()},
            }
            files = {**files, MANIFEST: json.dumps(manifest, indent=1).encode("utf-8")}
            for name, data in files.items():  # the manifest last
                with open(os.path.join(tmp, name), "wb") as fh:
                    fh.write(data)
                    fh.flush()
                    os.fsync(fh.fileno())
            try:
                os.rename(tmp, final)
            except OSError:
                # something is in the way: an entry get() rejected, or a concurrent writer's
                aside = os.path.join(parent, f".{key}.{uuid.uuid4().hex}.old")
                try:
                    os.rename(final, aside)
                except FileNotFoundError:
                    pass
                try:
                    os.rename(tmp, final)
                except OSError:
                    pass  # another writer got there first; its entry is as good as ours
                _remove(aside)
        finally:
            if os.path.lexists(tmp):
                _remove(tmp)

    def _remember(self, key: str, value: Any) -> None:
        self._memory[key] = value
        self._memory.move_to_end(key)
        while len(self._memory) > self.max_items:
            self._memory.popitem(last=False)

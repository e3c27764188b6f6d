"""The one mesh class: immutable arrays plus named per-vertex / per-face attributes.

A :class:`Mesh` never merges, reorders or repairs anything: vertex ``i`` of the
arrays you pass is vertex ``i`` of the mesh. Arrays are copied once and made
read-only, so derived quantities can be cached safely (``functools.cached_property``).
Filters return new meshes with :meth:`Mesh.replace` / :meth:`Mesh.with_attrs`.

Attribute names used by the built-in filters (see ``docs/concepts/attributes.md``):

========== ======== ================ ==============================================
name       kind     shape / dtype    meaning
========== ======== ================ ==============================================
sphere     vertex   (n, 3) float64   position on the unit sphere
disk_uv    vertex   (n, 2) float64   position in the unit disk of its half
half       vertex   (n,) int8        0 = north half, 1 = south half (seam: 0)
seam       vertex   (n,) bool        vertex lies on the cut seam
half       face     (m,) int8        0 = north half, 1 = south half
normal     vertex   (n, 3) float64   unit vertex normal
color      vertex   (n, 3|4) float64 colour in [0, 1]
========== ======== ================ ==============================================
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator, Mapping
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from toolkit import topology, triangles

__all__ = ["Mesh", "Attrs"]


def _frozen(array: Any, dtype: Any = None) -> np.ndarray:
    out = np.array(array, dtype=dtype, copy=True, order="C")
    out.setflags(write=False)
    return out


class Attrs(Mapping):
    """An immutable mapping ``name -> array`` whose arrays all have ``length`` rows."""

    def __init__(self, length: int, items: Mapping[str, Any] | None = None, kind: str = "vertex"):
        self._length = int(length)
        self._kind = kind
        data: dict[str, np.ndarray] = {}
        for name, value in (items or {}).items():
            arr = value if (isinstance(value, np.ndarray) and not value.flags.writeable) else _frozen(value)
            if arr.ndim == 0 or arr.shape[0] != self._length:
                raise ValueError(
                    f"{kind} attribute '{name}' has {arr.shape[0] if arr.ndim else 0} rows, "
                    f"expected {self._length} (one per {kind})"
                )
            data[str(name)] = arr
        self._data = data

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self._data[name]
        except KeyError:
            known = ", ".join(sorted(self._data)) or "none"
            raise KeyError(f"no {self._kind} attribute '{name}' (present: {known})") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}: {v.dtype}{list(v.shape)}" for k, v in self._data.items())
        return f"Attrs({inner})"

    def updated(self, items: Mapping[str, Any], drop: tuple[str, ...] = ()) -> Attrs:
        merged = {k: v for k, v in self._data.items() if k not in drop}
        merged.update(items)
        return Attrs(self._length, merged, self._kind)

    def take(self, index: NDArray[np.int64], length: int) -> Attrs:
        """Attributes of a new element set whose element ``j`` is old element ``index[j]``."""
        return Attrs(length, {k: v[index] for k, v in self._data.items()}, self._kind)


class Mesh:
    """A triangle mesh: ``vertices`` (n, 3) float64, ``faces`` (m, 3) int64, plus attributes.

    Parameters
    ----------
    vertices : (n_vertices, 3) array_like
        Positions, converted to float64.
    faces : (n_faces, 3) array_like
        Corner indices, converted to int64, counter-clockwise seen from outside.
    vertex_attrs, face_attrs : mapping of str to array_like, optional
        Named per-vertex (per-face) arrays, one row per vertex (face).
    meta : mapping, optional
        JSON-serialisable metadata (source path, symmetry plane, reports...).
    """

    __slots__ = ("vertices", "faces", "vertex_attrs", "face_attrs", "meta", "__dict__")

    def __init__(
        self,
        vertices: Any,
        faces: Any,
        vertex_attrs: Mapping[str, Any] | None = None,
        face_attrs: Mapping[str, Any] | None = None,
        meta: Mapping[str, Any] | None = None,
    ) -> None:
        v = _frozen(vertices, np.float64)
        f = _frozen(faces, np.int64)
        if v.size == 0:
            v = v.reshape(0, 3)
        if f.size == 0:
            f = f.reshape(0, 3)
        if v.ndim != 2 or v.shape[1] != 3:
            raise ValueError(f"vertices must have shape (n, 3), got {v.shape}")
        if f.ndim != 2 or f.shape[1] != 3:
            raise ValueError(f"faces must have shape (m, 3), got {f.shape}")
        if f.size and (f.min() < 0 or f.max() >= len(v)):
            raise ValueError(f"faces index vertices out of range: min {f.min()}, max {f.max()}, n_vertices {len(v)}")
        self.vertices: np.ndarray = v
        self.faces: np.ndarray = f
        self.vertex_attrs = (
            vertex_attrs
            if isinstance(vertex_attrs, Attrs) and len(v) == vertex_attrs._length
            else Attrs(len(v), vertex_attrs, "vertex")
        )
        self.face_attrs = (
            face_attrs if isinstance(face_attrs, Attrs) and len(f) == face_attrs._length else Attrs(len(f), face_attrs, "face")
        )
        self.meta: dict[str, Any] = dict(meta or {})

    # ----------------------------------------------------------------- copies
    def replace(self, **changes: Any) -> Mesh:
        """A new mesh with some of ``vertices, faces, vertex_attrs, face_attrs, meta`` replaced.

        Replacing ``vertices`` (``faces``) with a different count drops the vertex (face)
        attributes unless new ones are given.
        """
        unknown = set(changes) - {"vertices", "faces", "vertex_attrs", "face_attrs", "meta"}
        if unknown:
            raise TypeError(f"Mesh.replace() got unknown fields: {sorted(unknown)}")
        vertices = changes.get("vertices", self.vertices)
        faces = changes.get("faces", self.faces)
        va = changes.get("vertex_attrs")
        if va is None:
            va = self.vertex_attrs if len(vertices) == self.n_vertices else {}
        fa = changes.get("face_attrs")
        if fa is None:
            fa = self.face_attrs if len(faces) == self.n_faces else {}
        return Mesh(vertices, faces, va, fa, changes.get("meta", self.meta))

    def with_attrs(
        self,
        vertex: Mapping[str, Any] | None = None,
        face: Mapping[str, Any] | None = None,
        meta: Mapping[str, Any] | None = None,
        drop: tuple[str, ...] = (),
    ) -> Mesh:
        """A new mesh (sharing the arrays) with attributes / metadata added or replaced."""
        new_meta = {k: v for k, v in self.meta.items() if k not in drop}
        new_meta.update(meta or {})
        return Mesh(
            self.vertices,
            self.faces,
            self.vertex_attrs.updated(vertex or {}, drop),
            self.face_attrs.updated(face or {}, drop),
            new_meta,
        )

    # ------------------------------------------------------------- properties
    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])

    def has(self, name: str) -> bool:
        """True if ``name`` is a vertex attribute, face attribute or metadata key."""
        return name in self.vertex_attrs or name in self.face_attrs or name in self.meta

    @cached_property
    def bbox(self) -> tuple[np.ndarray, np.ndarray]:
        if self.n_vertices == 0:
            return np.zeros(3), np.zeros(3)
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    @cached_property
    def bbox_diagonal(self) -> float:
        lo, hi = self.bbox
        return float(np.linalg.norm(hi - lo))

    @cached_property
    def face_normals_raw(self) -> np.ndarray:
        """Unnormalised face normals (cross products): length = 2 × area (:func:`toolkit.triangles.face_cross`)."""
        return triangles.face_cross(self.vertices, self.faces)

    @cached_property
    def face_areas(self) -> np.ndarray:
        """Area of every face, (n_faces,) float64 (:func:`toolkit.triangles.triangle_areas`)."""
        return triangles.triangle_areas(self.vertices, self.faces)

    @cached_property
    def face_normals(self) -> np.ndarray:
        """Unit face normals, zero for degenerate faces, (n_faces, 3) float64."""
        return triangles.face_normals(self.vertices, self.faces, cross=self.face_normals_raw)

    @cached_property
    def vertex_normals(self) -> np.ndarray:
        """Area-weighted unit vertex normals (zero for isolated vertices), (n_vertices, 3) float64."""
        return triangles.vertex_normals(self.vertices, self.faces, cross=self.face_normals_raw)

    @cached_property
    def signed_volume(self) -> float:
        v = self.vertices
        f = self.faces
        c = v.mean(axis=0) if self.n_vertices else np.zeros(3)
        a, b, d = v[f[:, 0]] - c, v[f[:, 1]] - c, v[f[:, 2]] - c
        return float(np.einsum("ij,ij->i", a, np.cross(b, d)).sum() / 6.0)

    @cached_property
    def edges(self) -> np.ndarray:
        """Unique undirected edges, (n_edges, 2) int64 with ``edges[:, 0] < edges[:, 1]``."""
        return self._edge_table[0]

    @cached_property
    def edge_face_count(self) -> np.ndarray:
        """Number of faces on each of :attr:`edges`."""
        return self._edge_table[1]

    @cached_property
    def _edge_table(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        he = self.half_edges
        n = max(self.n_vertices, 1)
        key = np.minimum(he[:, 0], he[:, 1]) * n + np.maximum(he[:, 0], he[:, 1])  # 1-D keys: fast unique
        uniq, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
        edges = np.stack([uniq // n, uniq % n], axis=1)
        return edges.astype(np.int64), counts.astype(np.int64), inverse.reshape(-1).astype(np.int64)

    @cached_property
    def half_edges(self) -> np.ndarray:
        """Directed edges (3 m, 2): row ``3 f + k`` runs from corner k to corner k+1 of face f."""
        return topology.half_edges(self.faces)

    @cached_property
    def half_edge_to_edge(self) -> np.ndarray:
        """Index into :attr:`edges` of every half-edge."""
        return self._edge_table[2]

    @cached_property
    def euler_characteristic(self) -> int:
        used = np.unique(self.faces).size if self.n_faces else 0
        return int(used - len(self.edges) + self.n_faces)

    @cached_property
    def fingerprint(self) -> str:
        """blake2b digest of dtype, shape and bytes of every array (attributes included)."""
        h = hashlib.blake2b(digest_size=16)
        arrays = [("vertices", self.vertices), ("faces", self.faces)]
        arrays += [(f"v:{k}", self.vertex_attrs[k]) for k in sorted(self.vertex_attrs)]
        arrays += [(f"f:{k}", self.face_attrs[k]) for k in sorted(self.face_attrs)]
        for name, arr in arrays:
            h.update(f"{name}|{arr.dtype.str}|{arr.shape}|".encode())
            h.update(np.ascontiguousarray(arr).tobytes())
        return h.hexdigest()

    def __repr__(self) -> str:
        extra = ""
        if len(self.vertex_attrs):
            extra += f", vertex_attrs={sorted(self.vertex_attrs)}"
        if len(self.face_attrs):
            extra += f", face_attrs={sorted(self.face_attrs)}"
        return f"Mesh(n_vertices={self.n_vertices}, n_faces={self.n_faces}{extra})"

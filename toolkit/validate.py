"""Structural checks of triangle meshes, vectorised with numpy / scipy.

:func:`topology` measures everything ``symsphere check`` reports (boundary loops,
non-manifold edges and vertices, components, orientation, genus, degenerate and
duplicate faces, non-finite coordinates) in linear time. :func:`problems` turns a report
into one-line messages; :func:`require_closed_genus0` is the precondition of every filter
that needs a closed genus-0 surface. :func:`check_parameterization` and
:func:`attach_sphere` check a spherical parameterization (unit points, the mesh's faces,
no flipped face, total solid angle 4π) before it is used or reused from a file.
:func:`open3d_topology` cross-checks with Open3D's cheap legacy checks (its
``is_watertight`` / ``is_self_intersecting`` are quadratic and are not used).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import connected_components

from toolkit.errors import MeshValidationError, PreconditionError
from toolkit.measures import solid_angle_ratio
from toolkit.mesh import Mesh
from toolkit.triangles import flipped_faces

__all__ = [
    "Topology",
    "topology",
    "problems",
    "require_closed_genus0",
    "as_vertices",
    "as_faces",
    "open3d_topology",
    "mesh_problems",
    "degenerate_face_mask",
    "duplicate_face_mask",
    "check_scale",
    "MAX_DIAGONAL",
    "attach_sphere",
    "check_parameterization",
    "validated_sphere",
]

# A face whose area is below this fraction of bbox_diagonal² counts as zero-area.
ZERO_AREA = 1e-14
# Supported bounding-box diagonals: [1 / MAX_DIAGONAL, MAX_DIAGONAL] mesh units. Beyond, products of a
# few squared lengths (areas, cross-product norms, volumes) overflow or underflow float64.
MAX_DIAGONAL = 1e50


def _scale_problem(vertices: NDArray[np.float64]) -> tuple[float, str | None]:
    """The bounding-box diagonal of finite ``vertices`` and, unless it is 0 or within
    ``[1 / MAX_DIAGONAL, MAX_DIAGONAL]``, the one-line problem naming it."""
    if len(vertices) == 0:
        return 0.0, None
    with np.errstate(over="ignore", invalid="ignore"):
        extent = vertices.max(axis=0) - vertices.min(axis=0)
        biggest = float(np.abs(extent).max())
        diagonal = biggest * float(np.linalg.norm(extent / biggest)) if 0 < biggest < np.inf else biggest
    if diagonal == 0 or 1 / MAX_DIAGONAL <= diagonal <= MAX_DIAGONAL:
        return diagonal, None
    size = float(np.abs(vertices).max())
    return diagonal, (
        f"bounding-box diagonal = {diagonal:.3g}: must be within [{1 / MAX_DIAGONAL:g}, {MAX_DIAGONAL:g}] "
        f"mesh units; coordinates reach {size:.3g}, where areas and angles {'overflow' if diagonal > 1 else 'underflow'}"
        ". Rescale the mesh"
    )


def check_scale(vertices: NDArray[np.float64], where: str = "") -> float:
    """Raise :class:`MeshValidationError` unless the bounding-box diagonal of finite ``vertices`` is
    0 or within ``[1 / MAX_DIAGONAL, MAX_DIAGONAL]``; return the diagonal."""
    diagonal, problem = _scale_problem(vertices)
    if problem:
        prefix = f"{where}: " if where else ""
        raise MeshValidationError(prefix + problem)
    return diagonal


def as_vertices(vertices: Any) -> NDArray[np.float64]:
    """``vertices`` as a C-contiguous (n, 3) float64 array of finite values."""
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"`vertices` must have shape (n, 3), got {v.shape}")
    if not np.isfinite(v).all():
        raise ValueError(f"`vertices` has {int((~np.isfinite(v)).any(axis=1).sum())} non-finite rows")
    return v


def as_faces(faces: Any, n_vertices: int) -> NDArray[np.int64]:
    """``faces`` as a C-contiguous (m, 3) int64 array with indices in ``[0, n_vertices)``."""
    f = np.ascontiguousarray(faces, dtype=np.int64)
    if f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"`faces` must have shape (m, 3), got {f.shape}")
    if f.size and (f.min() < 0 or f.max() >= n_vertices):
        raise ValueError(f"`faces` indexes vertices outside [0, {n_vertices})")
    return f


@dataclass
class Topology:
    n_vertices: int
    n_faces: int
    n_nonfinite_vertices: int
    n_unreferenced_vertices: int
    n_degenerate_faces: int
    n_duplicate_faces: int
    n_edges: int
    n_boundary_edges: int
    n_boundary_loops: int
    n_nonmanifold_edges: int
    n_nonmanifold_vertices: int
    n_inconsistent_edges: int
    n_components: int
    euler_characteristic: int
    genus: int | None
    signed_volume: float
    first_boundary_edge: tuple[int, int] | None = None
    first_nonmanifold_edge: tuple[int, int] | None = None
    first_unreferenced_vertex: int | None = None

    @property
    def closed(self) -> bool:
        return self.n_boundary_edges == 0

    @property
    def manifold(self) -> bool:
        return self.n_nonmanifold_edges == 0 and self.n_nonmanifold_vertices == 0

    @property
    def oriented(self) -> bool:
        return self.n_inconsistent_edges == 0

    @property
    def outward(self) -> bool:
        return self.signed_volume > 0

    @property
    def is_closed_genus0(self) -> bool:
        return not problems(self)

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d.update(closed=self.closed, manifold=self.manifold, oriented=self.oriented, outward=self.outward)
        return d


def degenerate_face_mask(mesh: Mesh) -> NDArray[np.bool_]:
    """Faces with a repeated corner or (numerically) zero area."""
    f = mesh.faces
    repeated = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 0] == f[:, 2])
    scale = max(mesh.bbox_diagonal, 1e-300) ** 2
    with np.errstate(invalid="ignore"):
        tiny = ~(mesh.face_areas > ZERO_AREA * scale)
    return repeated | tiny


def duplicate_face_mask(faces: NDArray[np.int64]) -> NDArray[np.bool_]:
    """Faces whose vertex set repeats an earlier face's (any orientation); the first copy is kept."""
    if len(faces) == 0:
        return np.zeros(0, bool)
    key = np.sort(faces, axis=1)
    n = int(key.max()) + 1
    if n < 2**21:  # three indices fit one int64: 1-D unique is much faster than axis=0
        key = (key[:, 0] * n + key[:, 1]) * n + key[:, 2]
        _, first = np.unique(key, return_index=True)
    else:
        _, first = np.unique(key, axis=0, return_index=True)
    mask = np.ones(len(faces), bool)
    mask[first] = False
    return mask


def _components(n: int, a: NDArray[np.int64], b: NDArray[np.int64]) -> tuple[int, NDArray[np.int64]]:
    graph = sp.coo_matrix((np.ones(len(a), np.int8), (a, b)), shape=(n, n)).tocsr()
    return connected_components(graph, directed=False)


def topology(mesh: Mesh) -> Topology:
    """Measure the structural properties of ``mesh`` (see :class:`Topology`)."""
    V, F = mesh.vertices, mesh.faces
    n, m = len(V), len(F)
    nonfinite = int((~np.isfinite(V)).any(axis=1).sum()) if n else 0
    used = np.zeros(n, bool)
    used[F.ravel()] = True
    degenerate = int(degenerate_face_mask(mesh).sum()) if m else 0
    duplicate = int(duplicate_face_mask(F).sum())

    edges, counts = mesh.edges, mesh.edge_face_count
    he = mesh.half_edges
    he_edge = mesh.half_edge_to_edge
    boundary = counts == 1
    nonmanifold = counts > 2
    n_boundary_loops = 0
    first_boundary = None
    if boundary.any():
        be = edges[boundary]
        verts, inv = np.unique(be, return_inverse=True)
        inv = inv.reshape(-1, 2)
        n_boundary_loops, _ = _components(len(verts), inv[:, 0], inv[:, 1])
        first_boundary = (int(be[0, 0]), int(be[0, 1]))
    first_nonmanifold = None
    if nonmanifold.any():
        e0 = edges[nonmanifold][0]
        first_nonmanifold = (int(e0[0]), int(e0[1]))

    # Orientation: on a consistently oriented manifold edge the two half-edges run opposite ways.
    directed = he[:, 0] < he[:, 1]
    forward = np.bincount(he_edge, weights=directed, minlength=len(edges))
    inconsistent = int(((counts == 2) & (forward != 1)).sum())

    # Vertex manifoldness: corners around a vertex linked through shared edges form its fans.
    n_nonmanifold_vertices = 0
    if m:
        h = np.arange(3 * m)
        tail_corner = h
        head_corner = 3 * (h // 3) + (h % 3 + 1) % 3
        order = np.argsort(he_edge, kind="stable")
        first_of_edge = np.empty(len(edges), np.int64)
        first_of_edge[he_edge[order[::-1]]] = order[::-1]
        h0 = first_of_edge[he_edge]

        def corner_at(hh, vert):
            return np.where(he[hh, 0] == vert, tail_corner[hh], head_corner[hh])

        lo = edges[he_edge, 0]
        hi = edges[he_edge, 1]
        a = np.concatenate([corner_at(h, lo), corner_at(h, hi)])
        b = np.concatenate([corner_at(h0, lo), corner_at(h0, hi)])
        _, labels = _components(3 * m, a, b)
        corner_vertex = F.ravel()
        pairs = np.unique(corner_vertex * (3 * m) + labels)  # distinct (vertex, fan) pairs
        fans = np.bincount(pairs // (3 * m), minlength=n)
        n_nonmanifold_vertices = int((fans > 1).sum())

    n_components = 0
    if m:
        ncomp, labels = _components(n, edges[:, 0], edges[:, 1])
        n_components = int(np.unique(labels[used]).size)
    chi = int(used.sum() - len(edges) + m)
    genus = None
    if m and n_components == 1 and not boundary.any() and not nonmanifold.any() and n_nonmanifold_vertices == 0:
        genus = (2 - chi) // 2
    return Topology(
        n_vertices=n,
        n_faces=m,
        n_nonfinite_vertices=nonfinite,
        n_unreferenced_vertices=int(n - used.sum()),
        n_degenerate_faces=degenerate,
        n_duplicate_faces=duplicate,
        n_edges=len(edges),
        n_boundary_edges=int(boundary.sum()),
        n_boundary_loops=int(n_boundary_loops),
        n_nonmanifold_edges=int(nonmanifold.sum()),
        n_nonmanifold_vertices=n_nonmanifold_vertices,
        n_inconsistent_edges=inconsistent,
        n_components=n_components,
        euler_characteristic=chi,
        genus=genus,
        signed_volume=mesh.signed_volume if nonfinite == 0 else float("nan"),
        first_boundary_edge=first_boundary,
        first_nonmanifold_edge=first_nonmanifold,
        first_unreferenced_vertex=int(np.argmin(used)) if n and not used.all() else None,
    )


def _plural(count: int, word: str) -> str:
    return f"{count} {word}" + ("" if count == 1 else "s")


def problems(t: Topology, *, allow_unreferenced: bool = False) -> list[str]:
    """One-line descriptions of what keeps ``t`` from being a closed, outward genus-0 mesh.

    A vertex in no face is a problem: no face places it on the sphere, and the vertex order
    every per-vertex output keeps leaves no way to drop it silently (``allow_unreferenced``
    tolerates it, for counting only).
    """
    out: list[str] = []
    if t.n_faces == 0:
        return ["no faces"]
    if t.n_nonfinite_vertices:
        out.append(f"non-finite coordinates: {_plural(t.n_nonfinite_vertices, 'vertex')}".replace("vertexs", "vertices"))
    if t.n_components > 1:
        out.append(f"not one piece: {t.n_components} connected components")
    if t.n_boundary_edges:
        e = t.first_boundary_edge
        out.append(
            f"not closed: {_plural(t.n_boundary_loops, 'boundary loop')}, "
            f"{_plural(t.n_boundary_edges, 'boundary edge')} (first {e[0]}-{e[1]})"
        )
    if t.n_nonmanifold_edges:
        e = t.first_nonmanifold_edge
        out.append(f"non-manifold: {_plural(t.n_nonmanifold_edges, 'edge')} shared by more than two faces (first {e[0]}-{e[1]})")
    if t.n_nonmanifold_vertices:
        out.append(
            f"non-manifold: {t.n_nonmanifold_vertices} vertices where separate fans of faces meet"
            if t.n_nonmanifold_vertices != 1
            else "non-manifold: 1 vertex where separate fans of faces meet"
        )
    if t.n_inconsistent_edges:
        out.append(f"inconsistent orientation: {_plural(t.n_inconsistent_edges, 'edge')} whose two faces run the same way")
    if t.n_duplicate_faces:
        out.append(f"duplicate faces: {t.n_duplicate_faces}")
    if t.n_degenerate_faces:
        out.append(f"degenerate faces: {t.n_degenerate_faces} with zero area or a repeated corner")
    if t.genus is not None and t.genus != 0:
        out.append(f"not genus 0: genus {t.genus} (Euler characteristic {t.euler_characteristic})")
    if t.genus == 0 and not out and not t.outward:
        out.append(f"faces point inward: signed volume {t.signed_volume:.6g} < 0; run repair to reorient")
    if not allow_unreferenced and t.n_unreferenced_vertices:
        out.append(
            f"{t.n_unreferenced_vertices} of {t.n_vertices} vertices belong to no face "
            f"(first {t.first_unreferenced_vertex}); they have no place on the sphere. "
            "symsphere repair removes them"
        )
    return out


def mesh_problems(mesh: Mesh) -> tuple[Topology | None, list[str]]:
    """``(topology, problems)`` of ``mesh``: the one test of "closed, outward genus 0" that
    ``symsphere check``, ``mesh_check``, ``mesh_repair`` and every filter's precondition share.

    An unsupported scale is the only problem reported for a mesh of finite coordinates beyond
    :data:`MAX_DIAGONAL` (its topology is then None: areas and volumes would overflow).
    """
    if np.isfinite(mesh.vertices).all():  # non-finite ones are reported by problems()
        _, scale = _scale_problem(mesh.vertices)
        if scale:
            return None, [scale]
    t = topology(mesh)
    return t, problems(t)


def require_closed_genus0(mesh: Mesh, where: str = "") -> Topology:
    """Raise :class:`MeshValidationError` naming the first defect unless ``mesh`` is closed genus 0."""
    t, found = mesh_problems(mesh)
    if found:
        prefix = f"{where}: " if where else ""
        more = f" (and {len(found) - 1} more problem{'s' if len(found) > 2 else ''})" if len(found) > 1 else ""
        raise MeshValidationError(f"{prefix}{found[0]}{more}")
    assert t is not None
    return t


def open3d_topology(mesh: Mesh) -> dict[str, Any]:
    """Open3D's cheap legacy checks (edge/vertex manifold, orientable, Euler characteristic).

    Imports Open3D lazily (about 2 s the first time).
    """
    from toolkit.open3d_support import o3d

    tm = o3d().geometry.TriangleMesh(
        o3d().utility.Vector3dVector(np.array(mesh.vertices, dtype=np.float64)),
        o3d().utility.Vector3iVector(np.array(mesh.faces, dtype=np.int32)),
    )
    return {
        "edge_manifold": bool(tm.is_edge_manifold(allow_boundary_edges=False)),
        "edge_manifold_allow_boundary": bool(tm.is_edge_manifold(allow_boundary_edges=True)),
        "vertex_manifold": bool(tm.is_vertex_manifold()),
        "orientable": bool(tm.is_orientable()),
        "n_nonmanifold_edges": int(len(tm.get_non_manifold_edges(allow_boundary_edges=True))),
        "euler_characteristic": int(tm.euler_poincare_characteristic()),
    }


# ------------------------------------------------------------- sphere maps
UNIT_TOLERANCE = 1e-6
# With no face flipped the signed solid angles add up to 4π times the map's degree, an integer up
# to rounding; degree 1 (and no flip) is what makes the map a bijection.
COVER_TOLERANCE = 1e-6


def validated_sphere(sphere: Any, faces: np.ndarray, where: str, error: type[Exception] = PreconditionError) -> np.ndarray:
    """``sphere`` as unit float64 vectors, after checking it is a bijective parameterization of ``faces``.

    Raises ``error`` (one line, with counts) for a wrong shape, non-finite values, points off
    the unit sphere (beyond ``UNIT_TOLERANCE``), flipped / degenerate faces, or faces that
    cover the sphere other than once (total signed solid angle not 4π: a degree-2 cover has
    no local flip and 8π).
    """
    s = np.asarray(sphere, np.float64)
    if s.ndim != 2 or s.shape[1] != 3 or not np.isfinite(s).all():
        raise error(f"{where}: sphere positions must be finite (n_vertices, 3), got shape {s.shape}")
    radius = np.linalg.norm(s, axis=1)
    off = ~(np.abs(radius - 1.0) <= UNIT_TOLERANCE)
    if off.any():
        raise error(f"{where}: {int(off.sum())} vertices are not on the unit sphere")
    s = s / radius[:, None]
    flips = int(flipped_faces(s, faces).sum())
    if flips:
        raise error(
            f"{where}: {flips} of {len(faces)} faces flipped or degenerate on the sphere; not a bijective parameterization"
        )
    cover = solid_angle_ratio(s, faces)
    if not abs(cover - 1.0) <= COVER_TOLERANCE:
        raise error(
            f"{where}: the faces' solid angles add up to {cover:.6g} x 4π, not 4π: with no face flipped "
            f"they cover the sphere {cover:.3g} times; not a bijective parameterization"
        )
    return s


def check_parameterization(mesh: Mesh, where: str) -> np.ndarray:
    """The unit ``sphere`` of ``mesh``; :class:`PreconditionError` if it is missing or not bijective."""
    if "sphere" not in mesh.vertex_attrs:
        raise PreconditionError(f"{where}: input lacks vertex attribute 'sphere'; run spherical_parameterize first")
    return validated_sphere(mesh.vertex_attrs["sphere"], mesh.faces, where)


def attach_sphere(mesh: Mesh, other: Mesh, where: str = "--sphere") -> Mesh:
    """``mesh`` carrying the parameterization stored in ``other`` (a mesh read from a sphere PLY).

    ``other`` gives its ``sphere`` vertex attribute if it has one, else its vertex positions;
    its ``seam`` / ``half`` attributes come along. It must have the mesh's faces, unit-length
    positions, no flipped face and a total solid angle of 4π (it covers the sphere once); each
    violation is a one-line :class:`MeshValidationError`.
    """
    if other.n_vertices != mesh.n_vertices or other.n_faces != mesh.n_faces:
        raise MeshValidationError(
            f"{where}: {other.n_vertices} vertices and {other.n_faces} faces, but the mesh has "
            f"{mesh.n_vertices} and {mesh.n_faces}; the sphere must come from this mesh"
        )
    if not np.array_equal(other.faces, mesh.faces):
        n = int((other.faces != mesh.faces).any(axis=1).sum())
        raise MeshValidationError(f"{where}: {n} faces differ from the mesh's; the sphere must come from this mesh")
    raw = other.vertex_attrs["sphere"] if "sphere" in other.vertex_attrs else other.vertices
    sphere = validated_sphere(raw, mesh.faces, where, MeshValidationError)
    vertex = {"sphere": sphere}
    vertex.update({k: other.vertex_attrs[k] for k in ("seam", "half") if k in other.vertex_attrs})
    face = {k: other.face_attrs[k] for k in ("half",) if k in other.face_attrs}
    return mesh.with_attrs(vertex=vertex, face=face)

"""Split a closed genus-0 surface into two topological disks along one seam loop.

Faces are assigned to two halves (0 = north, 1 = south); the seam is the boundary
between the two face sets, so it runs along edges of the input mesh and no vertex is
inserted. Modes (method §2):

* ``plane``: a face goes north when the mean signed distance of its corners to the
  symmetry plane is positive (the plane's intersection curve, snapped to edges);
* ``voronoi``: two "most symmetric" seed vertices ``p`` and ``q`` (``p`` far from the
  plane whose mirror image lands closest to a vertex ``q``) and the boundary between
  their geodesic Voronoi regions (Dijkstra edge-graph distances), i.e. the zero set of
  ``d_p - d_q``; the ends of an approximate geodesic diameter are the fallback seeds;
* ``auto``: ``plane`` when it gives one balanced loop, otherwise ``voronoi``.

Whatever the mode, the assignment is repaired until both halves are disks: stray
components are moved to the other side, vertices where the seam touches itself are
absorbed into one side, and "ear" triangles (all three corners on the seam, which
would land flat on the equator) are handed to the other side. If a mode still fails,
the next one in the cascade is tried, ending with distance level sets from a seed,
which always yield a disk after repair on a genus-0 mesh.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import connected_components, dijkstra
from scipy.spatial import cKDTree

from toolkit.params import Choice, Int
from toolkit.registry import FilterSpec
from toolkit.topology import half_edge_twins, order_loop
from toolkit.triangles import triangle_areas
from toolkit.validate import as_faces, as_vertices

__all__ = ["symmetry_split", "NoDiskSplitError", "FILTER"]


class NoDiskSplitError(RuntimeError):
    """No attempt cut the mesh into two disks; tiny meshes such as a tetrahedron have no such seam.

    A seam loop on a tetrahedron either cuts off one face alone or passes through all four
    vertices, so a half is made of "ear" triangles only; callers can map such a mesh
    without a seam.
    """


class _Topo:
    """Face adjacency of a closed mesh (through shared edges), computed once."""

    def __init__(self, V, F):
        self.V, self.F = V, F
        self.m = len(F)
        self.n = len(V)
        twins = half_edge_twins(F)
        self.twins = twins
        self.nbr = (twins // 3).reshape(-1, 3)  # neighbour face across edge k of face f
        self.area = triangle_areas(V, F)
        self.tails = F.ravel()
        self.heads = np.roll(F, -1, axis=1).ravel()

    def components(self, mask: NDArray[np.bool_]) -> tuple[int, NDArray[np.int64]]:
        """Edge-connected components of the faces in ``mask`` (labels -1 outside)."""
        f = np.repeat(np.arange(self.m), 3)
        g = self.nbr.ravel()
        keep = mask[f] & mask[g]
        A = sp.csr_matrix((np.ones(int(keep.sum()), np.int8), (f[keep], g[keep])), shape=(self.m, self.m))
        ncomp, lab = connected_components(A, directed=False)
        # number the components met in ``mask`` 0.. in label order (the faces outside are
        # isolated nodes with labels of their own)
        lab = lab[mask]
        present = np.zeros(ncomp, bool)
        present[lab] = True
        out = np.full(self.m, -1, np.int64)
        out[mask] = (np.cumsum(present) - 1)[lab]
        return int(present.sum()), out

    def boundary(self, side: NDArray[np.int8]) -> NDArray[np.bool_]:
        """Half-edge mask of side-0 half-edges whose twin face is on side 1."""
        s = np.repeat(side, 3)
        return (s == 0) & (side[self.nbr.ravel()] == 1)

    def seam_vertices(self, side):
        b = self.boundary(side)
        seam = np.zeros(self.n, bool)
        seam[self.tails[b]] = True
        return seam, b


def _keep_largest(topo: _Topo, side: NDArray[np.int8]) -> bool:
    changed = False
    for s in (0, 1):
        mask = side == s
        if not mask.any():
            continue
        k, lab = topo.components(mask)
        if k > 1:
            sizes = np.bincount(lab[mask], weights=topo.area[mask] + 1e-300, minlength=k)
            big = int(np.argmax(sizes))
            move = mask & (lab != big)
            side[move] = 1 - s
            changed = True
    return changed


def _fix_pinches(topo: _Topo, side: NDArray[np.int8]) -> bool:
    """Vertices with more than one outgoing seam half-edge: give their whole star to one side."""
    b = topo.boundary(side)
    deg = np.bincount(topo.tails[b], minlength=topo.n)
    bad = np.flatnonzero(deg > 1)
    if bad.size == 0:
        return False
    is_bad = np.zeros(topo.n, bool)
    is_bad[bad] = True
    star = is_bad[topo.F].any(axis=1)
    # the star goes to the side holding most of its area (per vertex would be nicer; rare case)
    faces_of = np.flatnonzero(star)
    for v in bad:  # few vertices: a loop over pinch vertices only
        fv = faces_of[(topo.F[faces_of] == v).any(axis=1)]
        a0 = topo.area[fv][side[fv] == 0].sum()
        a1 = topo.area[fv][side[fv] == 1].sum()
        side[fv] = 0 if a0 >= a1 else 1
    return True


def _fix_ears(topo: _Topo, side: NDArray[np.int8], parity: int) -> bool:
    """Remove faces with all three corners on the seam ("ears").

    An ear with two seam edges (a tip) goes to the other side; only tips of one side move
    per round (``parity``), else a zigzag seam just swaps. An ear with fewer seam edges
    marks a neck one triangle wide: the stars of its seam corners off its seam edges go to
    the ear's side, which widens the neck.
    """
    seam, b = topo.seam_vertices(side)
    ear = seam[topo.F].all(axis=1)
    if not ear.any():
        return False
    s = np.repeat(side, 3)
    crossing = (s != side[topo.nbr.ravel()]).reshape(-1, 3)
    cross = crossing.sum(axis=1)
    tips = ear & (cross >= 2)
    if tips.any():
        sides = side[tips]
        s_pick = parity % 2 if (sides == parity % 2).any() else 1 - parity % 2
        pick = tips & (side == s_pick)
        side[pick] = 1 - side[pick]
        return True
    for f in np.flatnonzero(ear):  # necks are rare: loop over them only
        if not seam[topo.F[f]].all():
            continue
        # corners not on one of this face's seam edges
        on_edge = np.zeros(3, bool)
        for k in np.flatnonzero(crossing[f]):
            on_edge[k] = on_edge[(k + 1) % 3] = True
        for v in topo.F[f][~on_edge]:
            star = (topo.F == v).any(axis=1)
            side[star] = side[f]
        seam, _ = topo.seam_vertices(side)
    return True


def _is_disk_pair(topo: _Topo, side: NDArray[np.int8]) -> tuple[bool, str]:
    for s in (0, 1):
        mask = side == s
        if not mask.any():
            return False, f"half {s} is empty"
        k, _ = topo.components(mask)
        if k != 1:
            return False, f"half {s} has {k} components"
    seam, b = topo.seam_vertices(side)
    deg = np.bincount(topo.tails[b], minlength=topo.n)
    if (deg > 1).any():
        return False, f"seam touches itself at {int((deg > 1).sum())} vertices"
    n_seam = int(b.sum())
    for s in (0, 1):
        mask = side == s
        used = np.zeros(topo.n, bool)
        used[topo.F[mask].ravel()] = True
        n_faces = int(mask.sum())
        chi = int(used.sum()) - (3 * n_faces + n_seam) // 2 + n_faces
        if chi != 1:
            return False, f"half {s} has Euler characteristic {chi}"
    if seam[topo.F].all(axis=1).any():
        return False, "ear triangles on the seam"
    return True, ""


def _repair(topo: _Topo, side: NDArray[np.int8], max_rounds: int) -> tuple[NDArray[np.int8], bool, int]:
    side = side.copy()
    for r in range(max_rounds):
        changed = _keep_largest(topo, side)
        changed |= _fix_pinches(topo, side)
        if not changed:
            changed |= _fix_ears(topo, side, r)
        if not changed:
            ok, _ = _is_disk_pair(topo, side)
            return side, ok, r
    ok, _ = _is_disk_pair(topo, side)
    return side, ok, max_rounds


def _edge_graph(V, F):
    e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    w = np.linalg.norm(V[e[:, 0]] - V[e[:, 1]], axis=1)
    w = np.maximum(w, 1e-12 * max(w.max(), 1e-300))
    return sp.csr_matrix((w, (e[:, 0], e[:, 1])), shape=(len(V), len(V)))


def _voronoi_side(G, F, p: int, q: int) -> NDArray[np.int8]:
    d = dijkstra(G, directed=False, indices=[p, q])
    diff = (d[0] - d[1])[F].sum(axis=1)
    return np.where(diff <= 0, 0, 1).astype(np.int8)


def _symmetric_seeds(V, point, normal) -> tuple[int, int]:
    d = (V - point) @ normal
    far = np.flatnonzero(np.abs(d) >= 0.5 * np.abs(d).max())
    refl = V[far] - 2.0 * d[far, None] * normal[None, :]
    dist, q = cKDTree(V).query(refl)
    scale = np.abs(d[far])
    k = int(np.argmin(dist / scale))
    return int(far[k]), int(q[k])


def symmetry_split(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    *,
    point: NDArray[np.float64] | None = None,
    normal: NDArray[np.float64] | None = None,
    mode: str = "auto",
    max_rounds: int = 60,
    min_balance: float = 0.2,
) -> dict:
    """Assign the faces to two disk-shaped halves separated by one simple seam loop.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
    faces : (n_faces, 3) int64
        Closed genus-0, counter-clockwise seen from outside.
    point, normal : (3,) float64, optional
        The symmetry plane; default: through the area-weighted centroid with the normal of
        the largest principal axis of the vertex cloud.
    mode : {'auto', 'plane', 'voronoi'}
    max_rounds : int, optional
        Repair rounds per attempt. Default 60.
    min_balance : float, optional
        In ``auto``, the plane split is used only if the smaller half holds at least this
        fraction of the area. Default 0.2.

    Returns
    -------
    dict
        ``face_half`` (n_faces,) int8, ``vertex_half`` (n_vertices,) int8 (seam vertices 0),
        ``seam`` (n_vertices,) bool, ``seam_loop`` (L,) int64 ordered with half 0 on its left,
        ``mode_used`` str, ``seam_length`` float, ``area_balance`` float (area fraction of half 0),
        ``repair_rounds`` int, ``attempts`` list of str.

    Raises
    ------
    NoDiskSplitError
        If no attempt yields two disks (on genus-0 input seen only on meshes of a few faces,
        such as the tetrahedron).
    """
    V = as_vertices(vertices)
    F = as_faces(faces, len(V))
    if mode not in ("auto", "plane", "voronoi"):
        raise ValueError(f"`mode` must be one of auto, plane, voronoi, got {mode!r}")
    topo = _Topo(V, F)
    if (topo.twins < 0).any():
        raise ValueError(f"mesh is not closed: {int((topo.twins < 0).sum())} boundary half-edges")
    if point is None or normal is None:
        c = (V[F].mean(axis=1) * topo.area[:, None]).sum(0) / topo.area.sum()
        _, _, vt = np.linalg.svd(V - c, full_matrices=False)
        point = c if point is None else point
        normal = vt[0] if normal is None else normal
    point = np.asarray(point, np.float64)
    normal = np.asarray(normal, np.float64)
    normal = normal / np.linalg.norm(normal)
    total = topo.area.sum()
    attempts: list[str] = []

    def plane_side():
        d = ((V - point) @ normal)[F].sum(axis=1)
        return np.where(d > 0, 0, 1).astype(np.int8)

    def n_loops(side):
        return len(order_loop(F, side, topo.twins))

    G = None
    tries: list[tuple[str, object]] = []
    if mode in ("plane", "auto"):
        tries.append(("plane", plane_side))
    if mode in ("voronoi", "auto"):

        def vor_sym():
            nonlocal G
            G = _edge_graph(V, F) if G is None else G
            p, q = _symmetric_seeds(V, point, normal)
            if p == q:
                return None
            return _voronoi_side(G, F, p, q)

        def vor_diam():
            nonlocal G
            G = _edge_graph(V, F) if G is None else G
            a = int(np.argmax(dijkstra(G, directed=False, indices=0)))
            b = int(np.argmax(dijkstra(G, directed=False, indices=a)))
            return _voronoi_side(G, F, a, b)

        tries += [("voronoi", vor_sym), ("voronoi_diameter", vor_diam)]

    # last resort: level sets of the distance from one seed at several thresholds
    def level_set(frac):
        def make():
            nonlocal G
            G = _edge_graph(V, F) if G is None else G
            d = dijkstra(G, directed=False, indices=int(np.argmax(np.abs((V - point) @ normal))))
            fd = d[F].mean(axis=1)
            order = np.argsort(fd)
            cum = np.cumsum(topo.area[order])
            thr = fd[order][min(np.searchsorted(cum, frac * total), len(fd) - 1)]
            return np.where(fd <= thr, 0, 1).astype(np.int8)

        return make

    tries += [(f"level_set_{f:g}", level_set(f)) for f in (0.5, 0.4, 0.6, 0.3)]

    for name, make in tries:
        side0 = make()
        if side0 is None:
            attempts.append(f"{name}: degenerate seeds")
            continue
        if name == "plane" and mode == "auto":
            loops = n_loops(side0)
            bal = topo.area[side0 == 0].sum() / total
            if loops != 1 or min(bal, 1 - bal) < min_balance:
                attempts.append(f"plane: {loops} loops, balance {bal:.3f}")
                continue
        side, ok, rounds = _repair(topo, side0, max_rounds)
        if not ok:
            attempts.append(f"{name}: repair failed ({_is_disk_pair(topo, side)[1]})")
            continue
        bal = topo.area[side == 0].sum() / total
        if min(bal, 1 - bal) < 0.02 and name != tries[-1][0]:
            attempts.append(f"{name}: unbalanced after repair ({bal:.3f})")
            continue
        loops = order_loop(F, side, topo.twins)
        loop = loops[0]
        seam = np.zeros(len(V), bool)
        seam[loop] = True
        vh = np.zeros(len(V), np.int8)
        vh[F[side == 1].ravel()] = 1
        vh[seam] = 0
        p = V[loop]
        attempts.append(f"{name}: ok")
        return {
            "face_half": side,
            "vertex_half": vh,
            "seam": seam,
            "seam_loop": loop,
            "mode_used": name,
            "seam_length": float(np.linalg.norm(np.roll(p, -1, 0) - p, axis=1).sum()),
            "area_balance": float(bal),
            "repair_rounds": int(rounds),
            "attempts": attempts,
        }
    raise NoDiskSplitError(
        f"symmetry_split: no split of this {len(F)}-face mesh into two disks found ("
        + "; ".join(attempts)
        + "); a mesh of a few faces, such as the tetrahedron, may have "
        "none: spherical_parameterize maps those without a seam"
    )


FILTER = FilterSpec(
    id="symmetry_split",
    version=1,
    category="symmetry",
    summary="Cut a closed genus-0 mesh into two disks along one seam loop (symmetry plane or geodesic Voronoi).",
    params=(
        Choice(
            "mode",
            default="auto",
            choices=("auto", "plane", "voronoi"),
            doc="plane: cut along the symmetry plane; voronoi: boundary of the geodesic Voronoi regions of two "
            "mirror-symmetric vertices; auto: plane when it gives one balanced loop, else voronoi.",
        ),
        Int("max_rounds", default=60, min=1, max=1000, doc="Repair rounds (stray pieces, pinches, ears) per attempt."),
    ),
    produces=("half", "seam", "seam_loop"),
    report=("mode_used", "seam_length", "seam_vertices", "area_balance", "attempts"),
    preconditions=("closed_genus0",),
    references=(
        "'A spherical parameterization approach based on symmetry analysis of triangular meshes'.",
        "M. Kazhdan et al.: A Reflective Symmetry Descriptor for 3D Models. Algorithmica 2003.",
    ),
    description=__doc__,
    example='[[node]]\nid = "halves"\ntype = "symmetry_split"\ninputs = ["plane"]\nparams = { mode = "auto" }\n',
)


@FILTER.apply
def _apply(mesh, p, progress):
    plane = mesh.meta.get("symmetry_plane")
    point = normal = None
    if plane is not None:
        point, normal = np.asarray(plane["point"]), np.asarray(plane["normal"])
    r = symmetry_split(mesh.vertices, mesh.faces, point=point, normal=normal, mode=p.mode, max_rounds=p.max_rounds)
    out = mesh.with_attrs(
        vertex={"half": r["vertex_half"], "seam": r["seam"]},
        face={"half": r["face_half"]},
        meta={"seam_loop": [int(x) for x in r["seam_loop"]]},
    )
    return out, {
        "mode_used": r["mode_used"],
        "seam_length": r["seam_length"],
        "seam_vertices": int(len(r["seam_loop"])),
        "area_balance": r["area_balance"],
        "attempts": r["attempts"],
    }

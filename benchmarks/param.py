"""Benchmark the spherical parameterization over the shared genus-0 meshes.

Prints per mesh: angle / area distortion, flips, L2 stretch and seconds of
``spherical_parameterize``, beside the peer numbers where known (Praun-Hoppe angle/area
between the ends, Choi's conformal map at balance 0, Yueh's area-preserving map at 1),
and the ratio of the run time to one scipy ``splu`` factorization + solve of the same
mesh's cotangent Laplacian (one vertex pinned), and the targets met / not met: the Bunny's
speed (default <= 1 s and <= 3x that LU, balance 0 <= 0.9 s), the scale targets (the Bunny
at the default <= 6x LU, within 0.005 of the single-level relaxation where the coarse-to-fine
one ran; the scorpion's area <= 0.8, L2 stretch <= 3, 0 flips) and, with ``--big``, the
million-face row's (<= 30 s and <= 4x LU, <= 4 GB, 0 flips, angle / area / L2 within 0.01 of
the 69,666-face Bunny's) and the growth (the largest us/face within 1.5x of the smallest); with
``--huge``, the 4,458,624-face Bunny's (mapped within 16 GB, or refused by the memory budget in
one line before its first stage).

Usage::

    python benchmarks/param.py                       # all 18 genus-0 meshes
    python benchmarks/param.py --meshes bunny,spot   # names containing any of these
    python benchmarks/param.py --balance 0,0.5,1     # several trade-off settings
    python benchmarks/param.py --big                 # + growth from 10k to 1.1M faces (time, peak memory)
    python benchmarks/param.py --multilevel 1        # relax coarse to fine from this many faces on (0 never)
    python benchmarks/param.py --meshes none --huge  # only the 4.46M-face Bunny (within 16 GB, or the budget's refusal)
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np
from scipy.sparse.linalg import splu

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from filters.spherical_parameterize import DEFAULT_BALANCE, RELAX_MULTILEVEL_FACES, spherical_parameterize  # noqa: E402
from toolkit.io import read_mesh  # noqa: E402
from toolkit.operators import cotan_laplacian  # noqa: E402
from toolkit.shapes import subdivide_sphere  # noqa: E402

CORPUS = Path(os.environ.get("SYMSPHERE_MESHES", REPO.parent / "shared" / "meshes")) / "genus0"

# Praun & Hoppe 2003 (angle, area) as quoted in the project brief
PEERS = {
    "matthew__bunny": (0.297, 0.252),
    "common3d__spot": (0.288, 0.255),
    "odedstein__armadillo": (0.510, 0.398),
    "vhacd__horse": (0.530, 0.380),
}
# the balance ends' peers (angle, area, flips) as quoted in the project brief: Choi's
# linear conformal map for balance 0, Yueh's area-preserving map for balance 1
# (angle, area, flips); None where the brief quotes only one measure
CONFORMAL_PEERS = {
    "matthew__bunny": (0.018, 1.180, 3),
    "vhacd__horse": (0.053, 1.941, 1363),
    "odedstein__armadillo": (0.048, None, None),
    "common3d__spot": (0.058, None, None),
}
AREA_PEERS = {
    "matthew__bunny": (0.482, 0.036, 14),
    "odedstein__armadillo": (None, 0.063, None),
    "vhacd__horse": (None, 0.134, None),
    "common3d__spot": (None, 0.118, None),
}
# the factors: balance 0 within 1.2 x Choi's angle, balance 1 at or below Yueh's area
CHOI_FACTOR = 1.2
MONOTONE_TOL = 0.005
# the speed targets on the bunny: (seconds, ratio to one cotangent LU of the same mesh in
# the same run) per balance, None where none is set; and the million-face row's size,
# seconds and peak memory
SPEED_MESH = "matthew__bunny"
SPEED_TARGETS = {DEFAULT_BALANCE: (1.0, 3.0), 0.0: (0.9, None)}
BIG_TARGET_FACES, BIG_TARGET_SECONDS, BIG_TARGET_MB = 1_000_000, 30.0, 4096.0
# the scale targets: the Bunny at the default within this many LUs and within SINGLE_TOL of the
# single-level relaxation on angle and area; the million-face row within BIG_TOL of the Bunny's
# angle, area and L2 stretch and within BIG_TARGET_XLU LUs; the largest us/face of the growth
# within GROWTH_SPREAD of the smallest; the scorpion's area and L2 stretch at the default
SCALE_XLU, SINGLE_TOL, BIG_TOL, BIG_TARGET_XLU, GROWTH_SPREAD = 6.0, 0.005, 0.01, 4.0, 1.5
LIMB_MESH, LIMB_AREA, LIMB_L2 = "odedstein__scorpion", 0.8, 3.0
# the largest row (--huge): the million-face Bunny subdivided once more, and its memory target
HUGE_TARGET_FACES, HUGE_TARGET_MB = 4_000_000, 16384.0


def cpu_ticks() -> tuple[int, int] | None:
    """(steal, total) jiffies of all CPUs from /proc/stat, or None off Linux.

    On a shared VM the hypervisor can take a large share of the cores ("steal"); the
    benchmark prints that share beside its seconds, which are wall-clock times.
    """
    try:
        with open("/proc/stat") as fh:
            fields = [int(x) for x in fh.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    return (fields[7] if len(fields) > 7 else 0), sum(fields[:8])


def steal_share(before: tuple[int, int] | None) -> str:
    after = cpu_ticks()
    if before is None or after is None or after[1] <= before[1]:
        return "n/a"
    return f"{100.0 * (after[0] - before[0]) / (after[1] - before[1]):.0f} %"


def peer_column(name: str, balance: float) -> str:
    """The peer to compare with at this balance: Choi at 0, Yueh at 1, Praun-Hoppe between."""

    def fmt(values):
        return "/".join("-" if v is None else f"{v:.3f}" if isinstance(v, float) else str(v) for v in values)

    if balance == 0.0 and name in CONFORMAL_PEERS:
        return "Choi " + fmt(CONFORMAL_PEERS[name])
    if balance == 1.0 and name in AREA_PEERS:
        return "Yueh " + fmt(AREA_PEERS[name])
    if 0.0 < balance < 1.0 and name in PEERS:
        return "PH {:.3f}/{:.3f}".format(*PEERS[name])
    return ""


def beats_peer(r: dict, balance: float) -> bool | None:
    """Whether a row meets the issue's target against its peer (None: no peer at this balance)."""
    name = r["name"]
    if r["flips"]:
        return False if name in PEERS or name in CONFORMAL_PEERS or name in AREA_PEERS else None
    if balance == 0.0 and name in CONFORMAL_PEERS:
        return r["angle"] <= CHOI_FACTOR * CONFORMAL_PEERS[name][0]
    if balance == 1.0 and name in AREA_PEERS:
        return r["area"] <= AREA_PEERS[name][1]
    if balance == DEFAULT_BALANCE and name in PEERS:
        return r["angle"] <= PEERS[name][0] and r["area"] <= PEERS[name][1]
    return None


def cotan_splu_seconds(V: np.ndarray, F: np.ndarray, repeats: int = 2) -> float:
    """Best time of one splu factorization + 2-column solve of the cotangent Laplacian."""
    n = len(V)
    L = cotan_laplacian(V, F).tocsc()[1:, 1:].tocsc()
    b = np.ones((n - 1, 2))
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        splu(L, permc_spec="COLAMD").solve(b)
        best = min(best, time.perf_counter() - t)
    return best


def run(
    name: str, V: np.ndarray, F: np.ndarray, balance: float, multilevel: int | None = None, max_faces: int | None = None
) -> dict:
    kw = {} if multilevel is None else {"relax_multilevel": multilevel}
    if max_faces is not None:
        kw["relax_max_faces"] = max_faces
    S, rep = spherical_parameterize(V, F, balance=balance, measure_stages=False, **kw)
    d = rep["final"]
    return {
        "name": name,
        "faces": len(F),
        "angle": d["angle"],
        "area": d["area"],
        "flips": d["flips"],
        "sar": d["solid_angle_ratio"],
        "l2": d["stretch_l2"],
        "seconds": rep["seconds"]["total"],
        "stage_seconds": rep["seconds"],
        "notes": rep["notes"],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--meshes", default="", help="comma-separated substrings of mesh names (default: all)")
    ap.add_argument("--balance", default=str(DEFAULT_BALANCE), help="comma-separated balance values")
    ap.add_argument("--big", action="store_true", help="also print the growth over the Bunny from ~10k to ~1.1M faces")
    ap.add_argument("--stages", action="store_true", help="print the seconds of every stage")
    ap.add_argument(
        "--huge", action="store_true", help="also map the 4.46M-face Bunny (peak memory; set SYMSPHERE_MEMORY_BUDGET)"
    )
    ap.add_argument("--multilevel", type=int, default=None, help="spherical_parameterize's relax_multilevel (default: its own)")
    ap.add_argument(
        "--relax-max-faces", type=int, default=None, help="spherical_parameterize's relax_max_faces (default: its own)"
    )
    args = ap.parse_args(argv)
    if not CORPUS.is_dir():
        print(f"shared corpus not found at {CORPUS}")
        return 1
    wanted = [w for w in args.meshes.split(",") if w]
    paths = sorted(p for p in CORPUS.iterdir() if not wanted or any(w in p.stem for w in wanted))
    balances = [float(b) for b in args.balance.split(",")]
    head = (
        f"{'mesh':32s} {'faces':>7s} {'bal':>4s} {'angle':>6s} {'area':>6s} {'flips':>5s} {'L2':>8s} "
        f"{'sec':>6s} {'xLU':>5s}  peer angle/area/flips"
    )
    print(head)
    print("-" * len(head))
    ticks = cpu_ticks()
    targets: list[bool] = []
    speed: list[str] = []
    fronts: dict[str, list[tuple[float, float, float]]] = {}
    for path in paths:
        mesh = read_mesh(path)
        V, F = np.asarray(mesh.vertices), np.asarray(mesh.faces)
        lu = cotan_splu_seconds(V, F)
        for b in balances:
            r = run(path.stem, V, F, b, args.multilevel, args.relax_max_faces)
            peer_s = peer_column(path.stem, b)
            met = beats_peer(r, b)
            if met is not None:
                peer_s += " met" if met else " NOT met"
                targets.append(met)
            print(
                f"{r['name']:32s} {r['faces']:7d} {b:4.2f} {r['angle']:6.3f} {r['area']:6.3f} {r['flips']:5d} "
                f"{r['l2']:8.3g} {r['seconds']:6.2f} {r['seconds'] / lu:5.1f}  {peer_s}",
                flush=True,
            )
            fronts.setdefault(path.stem, []).append((b, r["angle"], r["area"]))
            if path.stem == SPEED_MESH and b in SPEED_TARGETS:
                speed.append(speed_line(b, r["seconds"], r["seconds"] / lu))
            if path.stem == SPEED_MESH and b == DEFAULT_BALANCE:
                speed.append(scale_line(r, r["seconds"] / lu, V, F, b, args))
            if path.stem == LIMB_MESH and b == DEFAULT_BALANCE:
                speed.append(
                    f"limb target, {LIMB_MESH} at the default: area {r['area']:.3f} (<= {LIMB_AREA:g}: "
                    f"{verdict(r['area'] <= LIMB_AREA)}), L2 {r['l2']:.2f} (<= {LIMB_L2:g}: "
                    f"{verdict(r['l2'] <= LIMB_L2)}), flips {r['flips']} ({verdict(r['flips'] == 0)})"
                )
            if args.stages:
                print("    " + ", ".join(f"{k} {v:.2f}" for k, v in r["stage_seconds"].items()))
            if r["notes"]:
                print("    notes: " + "; ".join(r["notes"]))
    if targets:
        print(f"peer targets met: {sum(targets)} of {len(targets)} rows")
    for line in speed:
        print(line)
    if len(balances) > 1:
        # the front must be monotone: angle never down, area never up as balance grows (within
        # MONOTONE_TOL: on a round sphere every balance gives the identity up to discretisation)
        bad = []
        for name, rows in fronts.items():
            rows.sort()
            bad += [
                f"{name} {b0:g}->{b1:g}"
                for (b0, a0, r0), (b1, a1, r1) in zip(rows, rows[1:])
                if a1 < a0 - MONOTONE_TOL or r1 > r0 + MONOTONE_TOL
            ]
        print("balance monotone on every mesh" if not bad else "balance NOT monotone: " + ", ".join(bad))
    print(f"CPU time taken by the hypervisor (steal) during the table: {steal_share(ticks)}")
    if args.big:
        growth(balances[0], args.stages, args.multilevel, args.relax_max_faces)
    if args.huge:
        huge(balances[0], args.stages, args.multilevel, args.relax_max_faces)
    return 0


def verdict(ok: bool) -> str:
    return "met" if ok else "NOT met"


def speed_line(balance: float, seconds: float, xlu: float) -> str:
    """The issue's speed target for the bunny at ``balance``, against this run's seconds and LU ratio."""
    limit, ratio = SPEED_TARGETS[balance]
    out = f"speed target, {SPEED_MESH} at balance {balance:g}: {seconds:.2f} s (<= {limit:g} s: {verdict(seconds <= limit)})"
    if ratio is not None:
        out += f", {xlu:.1f}x LU (<= {ratio:g}: {verdict(xlu <= ratio)})"
    return out


def scale_line(r: dict, xlu: float, V: np.ndarray, F: np.ndarray, balance: float, args) -> str:
    """The Bunny's scale target: its LU ratio, and where it ran coarse to fine, its distance to the single-level map."""
    out = f"scale target, {SPEED_MESH} at the default: {xlu:.1f}x LU (<= {SCALE_XLU:g}: {verdict(xlu <= SCALE_XLU)})"
    multilevel = args.multilevel if args.multilevel is not None else RELAX_MULTILEVEL_FACES
    if multilevel and len(F) >= multilevel:
        one = run(SPEED_MESH, V, F, balance, 0, args.relax_max_faces)
        da, dr = abs(r["angle"] - one["angle"]), abs(r["area"] - one["area"])
        out += (
            f"; single-level {one['angle']:.4f} / {one['area']:.4f} in {one['seconds']:.2f} s, differences "
            f"{da:.4f} / {dr:.4f} (<= {SINGLE_TOL:g}: {verdict(max(da, dr) <= SINGLE_TOL)})"
        )
    return out


def bunny_sizes():
    """The Bunny from ~10k to ~1.1M faces: quadric decimations of it, itself, then 1->4 subdivisions."""
    import pymeshlab

    mesh = read_mesh(CORPUS / "matthew__bunny.off")
    V, F = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    for target in (10_000, 30_000):
        ms = pymeshlab.MeshSet()
        ms.add_mesh(pymeshlab.Mesh(V, F))
        ms.meshing_decimation_quadric_edge_collapse(targetfacenum=target, preservetopology=True, preservenormal=True)
        m = ms.current_mesh()
        yield "bunny decimated", m.vertex_matrix().astype(np.float64), m.face_matrix().astype(np.int64)
    yield "bunny", V, F
    while len(F) < BIG_TARGET_FACES:
        V, F = subdivide_sphere(V, F, project=False)
        yield "bunny subdivided", V, F


def growth(balance: float, stages: bool, multilevel: int | None = None, max_faces: int | None = None) -> None:
    """Seconds per face from ~10k to ~1.1M faces (the n log n claim), each beside one cotangent LU.

    Where the relaxation stops at ``relax_max_faces`` the curve has a step there; the last
    row also prints the peak memory of this process and the million-face targets, its
    measures against the Bunny's own row.
    """
    print(
        f"\ngrowth at balance {balance:g} (us/face: microseconds per face; exponent: d log t / d log n "
        "from the row above; xLU: one COLAMD LU + solve of the same cotangent Laplacian)"
    )
    head = (
        f"{'mesh':18s} {'faces':>8s} {'angle':>6s} {'area':>6s} {'L2':>6s} {'flips':>5s} {'sec':>7s} "
        f"{'us/face':>8s} {'exponent':>8s} {'xLU':>6s}"
    )
    print(head)
    print("-" * len(head))
    prev, last, last_xlu, base = None, None, float("nan"), None
    per_face = []
    for name, V, F in bunny_sizes():
        ticks = cpu_ticks()
        lu = cotan_splu_seconds(V, F, repeats=1)
        t = time.perf_counter()
        r = run(name, V, F, balance, multilevel, max_faces)
        sec = time.perf_counter() - t
        slope = f"{np.log(sec / prev[1]) / np.log(len(F) / prev[0]):8.2f}" if prev else f"{'':8s}"
        print(
            f"{name:18s} {len(F):8d} {r['angle']:6.3f} {r['area']:6.3f} {r['l2']:6.3f} {r['flips']:5d} {sec:7.2f} "
            f"{1e6 * sec / len(F):8.1f} {slope} {sec / lu:6.1f}  (steal {steal_share(ticks)})",
            flush=True,
        )
        if stages:
            print("    " + ", ".join(f"{k} {v:.2f}" for k, v in r["stage_seconds"].items()))
        if name == "bunny":
            base = r
        per_face.append(1e6 * sec / len(F))
        prev, last, last_xlu = (len(F), sec), r, sec / lu
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"peak RSS {peak:.0f} MB")
    if per_face:
        spread = per_face[-1] / min(per_face)
        print(
            f"growth target: the largest mesh's us/face {per_face[-1]:.1f} = {spread:.2f}x the smallest's "
            f"(<= {GROWTH_SPREAD:g}: {verdict(spread <= GROWTH_SPREAD)})"
        )
    if prev is not None and prev[0] >= BIG_TARGET_FACES:
        # the LU ratio beside the seconds: this machine's speed varies up to 2x from hour to hour
        print(
            f"speed target, {prev[0]} faces: {prev[1]:.1f} s = {last_xlu:.2f}x LU (<= {BIG_TARGET_SECONDS:g} s: "
            f"{verdict(prev[1] <= BIG_TARGET_SECONDS)}; <= {BIG_TARGET_XLU:g}x LU: "
            f"{verdict(last_xlu <= BIG_TARGET_XLU)}), peak RSS (<= {BIG_TARGET_MB / 1024:g} GB: "
            f"{verdict(peak <= BIG_TARGET_MB)}), flips {last['flips']} ({verdict(last['flips'] == 0)})"
        )
        if base is not None:
            gaps = {k: last[k] - base[k] for k in ("angle", "area", "l2")}
            print(
                f"scale target, {prev[0]} faces against the {base['faces']}-face Bunny: "
                + ", ".join(f"{k} {last[k]:.3f} ({gaps[k]:+.3f})" for k in gaps)
                + f" (each within {BIG_TOL:g}: {verdict(all(g <= BIG_TOL for g in gaps.values()))})"
            )


def huge(balance: float, stages: bool, multilevel: int | None = None, max_faces: int | None = None) -> None:
    """The Bunny subdivided past ``HUGE_TARGET_FACES``: mapped within ``HUGE_TARGET_MB`` of peak
    memory, or refused by the memory budget before its first stage (the refusal printed)."""
    from toolkit.errors import ResourceLimitError

    mesh = read_mesh(CORPUS / "matthew__bunny.off")
    V, F = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    while len(F) < HUGE_TARGET_FACES:
        V, F = subdivide_sphere(V, F, project=False)
    print(f"\nhuge row at balance {balance:g}: {len(F)} faces")
    ticks = cpu_ticks()
    t = time.perf_counter()
    try:
        r = run("bunny subdivided", V, F, balance, multilevel, max_faces)
    except ResourceLimitError as exc:
        print(f"huge target, {len(F)} faces: refused before its first stage (met): {exc}")
        return
    sec = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(
        f"angle {r['angle']:.3f} area {r['area']:.3f} L2 {r['l2']:.3f} flips {r['flips']} {sec:.1f} s "
        f"{1e6 * sec / len(F):.1f} us/face (steal {steal_share(ticks)})"
    )
    if stages:
        print("    " + ", ".join(f"{k} {v:.2f}" for k, v in r["stage_seconds"].items()))
    if r["notes"]:
        print("    notes: " + "; ".join(r["notes"]))
    print(
        f"huge target, {len(F)} faces: mapped, peak RSS {peak:.0f} MB (<= {HUGE_TARGET_MB / 1024:g} GB: "
        f"{verdict(peak <= HUGE_TARGET_MB)}), flips {r['flips']} ({verdict(r['flips'] == 0)})"
    )


if __name__ == "__main__":
    raise SystemExit(main())

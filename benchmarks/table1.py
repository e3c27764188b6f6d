"""The paper's Table 1 beside our runs of the same methods on the paper's models.

The paper compares its method ("Ours") with Zayer et al. 2006 and Saba et al. 2005 (here
``zayer_curvilinear`` and ``saba_embedding``). Two of our methods stand for "Ours":
``paper`` is ``spherical_parameterize`` with ``method = "paper"`` (the paper's pipeline in
the reading that reproduces its table, ``docs/concepts/paper_method.md``), ``symmetry`` the
default method (the paper's stages, then the global relaxation). ``choi`` (Choi-Lam-Lui
2015, ``choi_conformal``) adds the conformal reference. The paper's models we have at its face
counts are the Skull and the Gargoyle (``table1/``) and the Bunny (``genus0/matthew__bunny``);
other corpus meshes have no paper row. For each of the three, the paper preset's check is
printed: 0 flips, and angle and area each within ±0.05 of the paper's. The paper's seconds
are on a 2009 PC in Matlab 7.2 and do not compare with ours; angle / area are the paper's
measures (``toolkit.measures.distortion``).

Usage::

    python benchmarks/table1.py                              # skull, gargoyle, matthew__bunny: paper, symmetry
    python benchmarks/table1.py --methods paper,symmetry,zayer,saba,choi
    python benchmarks/table1.py --meshes bunny,spot,horse    # corpus names containing any of these
    python benchmarks/table1.py --meshes all --methods zayer,choi
    python benchmarks/table1.py --saba-seconds 30            # a larger budget for Saba
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from toolkit.app.compare import compare  # noqa: E402
from toolkit.io import read_mesh  # noqa: E402

MESHES = Path(os.environ.get("SYMSPHERE_MESHES", REPO.parent / "shared" / "meshes"))
CORPORA = (MESHES / "table1", MESHES / "genus0")

#: the paper's Table 1: model -> (triangles, {method: (angle, area, seconds)})
PAPER = {
    "Skull": (40000, {"symmetry": (0.12, 0.07, 6.9), "zayer": (0.21, 0.10, 4.7), "saba": (0.16, 0.52, 115.6)}),
    "Hygeia": (53736, {"symmetry": (0.11, 0.10, 8.8), "zayer": (0.17, 0.12, 6.9), "saba": (0.18, 0.38, 160.1)}),
    "Gargoyle": (20000, {"symmetry": (0.39, 0.46, 4.4), "zayer": (0.41, 0.52, 2.6), "saba": (0.32, 1.09, 92.1)}),
    "Manbody": (35998, {"symmetry": (0.54, 0.82, 6.5), "zayer": (0.58, 0.87, 4.3), "saba": (0.26, 1.38, 198.0)}),
    "Bimba": (149524, {"symmetry": (0.29, 0.32, 27.9), "saba": (0.23, 1.02, 1425.9)}),
    "Bunny": (69666, {"symmetry": (0.23, 0.28, 11.9), "zayer": (0.27, 0.41, 9.3)}),
}
#: our corpus file stem -> the paper's model
SAME_MODEL = {"nathanbert__skull": "Skull", "jiexunxu__gargoyle": "Gargoyle", "matthew__bunny": "Bunny"}
#: our method -> (compare's method, its parameters, the paper's row it stands beside)
OUR_METHODS = {
    "paper": ("symmetry", {"method": "paper"}, "symmetry"),
    "symmetry": ("symmetry", {}, "symmetry"),
    "zayer": ("zayer", {}, "zayer"),
    "saba": ("saba", {}, "saba"),
    "choi": ("choi", {}, None),
}
#: the paper preset meets the table when angle and area are each this close to the paper's
TOLERANCE = 0.05


def _meshes(spec: str) -> list[Path]:
    files = sorted(p for d in CORPORA if d.is_dir() for p in d.iterdir() if p.suffix in (".off", ".obj", ".ply"))
    if spec == "all":
        return files
    keys = [k.strip() for k in spec.split(",") if k.strip()]
    return [p for p in files if any(k in p.stem for k in keys)]


def _cell(x, fmt):
    return "—" if x is None else fmt.format(x)


def _run(mesh, method: str, params: dict) -> dict:
    """One row of ``compare`` for one of :data:`OUR_METHODS` (its name in the row)."""
    name, fixed, _ = OUR_METHODS[method]
    given = {**fixed, **params.get(method, {})}
    row = compare(mesh, [name], params={name: given} if given else None)["rows"][0]
    return row | {"method": method}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--meshes", default="nathanbert__skull,jiexunxu__gargoyle,matthew__bunny", help="'all' or comma-separated name parts"
    )
    ap.add_argument("--methods", default="paper,symmetry", help="comma-separated: " + ", ".join(OUR_METHODS))
    ap.add_argument("--saba-seconds", type=float, default=None, help="saba_embedding max_seconds")
    args = ap.parse_args(argv)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    unknown = [m for m in methods if m not in OUR_METHODS]
    if unknown:
        ap.error(f"unknown method(s) {', '.join(unknown)}; known: {', '.join(OUR_METHODS)}")
    params = {"saba": {"max_seconds": args.saba_seconds}} if args.saba_seconds is not None else {}

    print("Paper, Table 1 (angle / area / seconds on a 3.2 GHz PC, Matlab 7.2):")
    for model, (tris, rows) in PAPER.items():
        cells = ", ".join(f"{m} {a:.2f}/{b:.2f}/{s:.1f}" for m, (a, b, s) in rows.items())
        print(f"  {model:9s} {tris:7d}  {cells}")
    print()
    head = (
        f"{'mesh':24s} {'faces':>7s} {'method':9s} {'angle':>7s} {'area':>7s} {'L2':>9s} {'flips':>6s} "
        f"{'seconds':>8s}  {'paper angle/area':>16s}"
    )
    print(head)
    print("-" * len(head))
    checks = []
    for path in _meshes(args.meshes):
        mesh = read_mesh(str(path))
        model = SAME_MODEL.get(path.stem)
        paper = PAPER.get(model or "", (None, {}))[1]
        for method in methods:
            r = _run(mesh, method, params)
            ref = paper.get(OUR_METHODS[method][2] or "")
            ref_txt = f"{ref[0]:.2f}/{ref[1]:.2f}" if ref else ""
            line = (
                f"{path.stem:24s} {len(mesh.faces):7d} {method:9s} {_cell(r['angle'], '{:.3f}'):>7s} "
                f"{_cell(r['area'], '{:.3f}'):>7s} {_cell(r['stretch_l2'], '{:.2f}'):>9s} "
                f"{_cell(r['flips'], '{:d}'):>6s} {_cell(r['seconds'], '{:.2f}'):>8s}  {ref_txt:>16s}"
            )
            if r["error"]:
                line += f"  {r['error']}"
            print(line, flush=True)
            if method == "paper" and ref:
                checks.append((path.stem, model, r, ref))
    if checks:
        print()
        print(f"Paper preset against the paper's Table 1 (met: 0 flips, angle and area within ±{TOLERANCE}):")
        for stem, model, r, ref in checks:
            if r["error"]:
                print(f"  {model:9s} ({stem}): not met ({r['error']})")
                continue
            da, dr = r["angle"] - ref[0], r["area"] - ref[1]
            ok = r["flips"] == 0 and abs(da) <= TOLERANCE and abs(dr) <= TOLERANCE
            print(
                f"  {model:9s} ({stem}): angle {r['angle']:.3f} ({da:+.3f}), area {r['area']:.3f} ({dr:+.3f}), "
                f"{r['flips']} flips: {'met' if ok else 'not met'}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())

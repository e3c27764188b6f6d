"""The paper's Table 1 beside our runs of the same four methods, on the meshes we have.

The paper compares its method ("Ours", here ``symmetry`` = ``spherical_parameterize``)
with Zayer et al. 2006 and Saba et al. 2005 (here ``zayer_curvilinear`` and
``saba_embedding``); ``choi`` (Choi-Lam-Lui 2015, ``choi_conformal``) adds the conformal
reference. Only the Bunny (``matthew__bunny``, 69,666 faces) is both in the paper and in
our corpus; for the other corpus meshes there is no paper row. The paper's seconds are on a
2009 PC in Matlab 7.2 and do not compare with ours; angle / area are the same measures
(``toolkit.measures.distortion``).

Usage::

    python benchmarks/table1.py                              # matthew__bunny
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

from toolkit.app.compare import DEFAULT_METHODS, compare  # noqa: E402

CORPUS = Path(os.environ.get("SYMSPHERE_MESHES", REPO.parent / "shared" / "meshes")) / "genus0"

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
SAME_MODEL = {"matthew__bunny": "Bunny"}


def _meshes(spec: str) -> list[Path]:
    files = sorted(p for p in CORPUS.iterdir() if p.suffix in (".off", ".obj", ".ply"))
    if spec == "all":
        return files
    keys = [k.strip() for k in spec.split(",") if k.strip()]
    return [p for p in files if any(k in p.stem for k in keys)]


def _cell(x, fmt):
    return "—" if x is None else fmt.format(x)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--meshes", default="matthew__bunny", help="'all' or comma-separated name parts")
    ap.add_argument("--methods", default=",".join(DEFAULT_METHODS))
    ap.add_argument("--saba-seconds", type=float, default=None, help="saba_embedding max_seconds")
    args = ap.parse_args(argv)
    params = {"saba": {"max_seconds": args.saba_seconds}} if args.saba_seconds is not None else {}
    methods = [m.strip() for m in args.methods.split(",")]
    params = {k: v for k, v in params.items() if k in methods}

    print("Paper, Table 1 (angle / area / seconds on a 3.2 GHz PC, Matlab 7.2):")
    for model, (tris, rows) in PAPER.items():
        cells = ", ".join(f"{m} {a:.2f}/{b:.2f}/{s:.1f}" for m, (a, b, s) in rows.items())
        print(f"  {model:9s} {tris:7d}  {cells}")
    print()
    head = f"{'mesh':24s} {'faces':>7s} {'method':9s} {'angle':>7s} {'area':>7s} {'L2':>9s} {'flips':>6s} " \
           f"{'seconds':>8s}  {'paper angle/area':>16s}"
    print(head)
    print("-" * len(head))
    for path in _meshes(args.meshes):
        result = compare(str(path), methods, params=params)
        paper = PAPER.get(SAME_MODEL.get(path.stem, ""), (None, {}))[1]
        for r in result["rows"]:
            ref = paper.get(r["method"])
            ref_txt = f"{ref[0]:.2f}/{ref[1]:.2f}" if ref else ""
            line = (f"{path.stem:24s} {result['n_faces']:7d} {r['method']:9s} {_cell(r['angle'], '{:.3f}'):>7s} "
                    f"{_cell(r['area'], '{:.3f}'):>7s} {_cell(r['stretch_l2'], '{:.2f}'):>9s} "
                    f"{_cell(r['flips'], '{:d}'):>6s} {_cell(r['seconds'], '{:.2f}'):>8s}  {ref_txt:>16s}")
            if r["error"]:
                line += f"  {r['error']}"
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

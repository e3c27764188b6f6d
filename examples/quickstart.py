"""symsphere in Python, start to end on Spot: check, parameterize, remesh, geometry image, pictures.

Usage: ``python examples/quickstart.py [OUTDIR]`` (default ``out/quickstart``; replaced if it exists).

Each step is one call; the inputs are the meshes people already hold (here a trimesh when it is
installed, else plain ``(V, F)`` arrays), and the results come back in the same kind.
"""

import os
import shutil
import sys

import numpy as np

import symsphere

HERE = os.path.dirname(os.path.abspath(__file__))
SPOT = os.path.join(HERE, "spot.obj")


def load_spot():
    """Spot as a trimesh (vertex order of the file: no processing), or as (V, F) arrays without trimesh."""
    try:
        import trimesh
    except ImportError:
        from toolkit.io import read_mesh

        m = read_mesh(SPOT)
        return np.array(m.vertices), np.array(m.faces)
    return trimesh.load(SPOT, process=False, maintain_order=True)


def n_faces(mesh):
    """Face count of a trimesh or of (V, F) arrays."""
    return len(mesh.faces) if hasattr(mesh, "faces") else len(mesh[1])


def main(out: str) -> int:
    if os.path.isdir(out):
        shutil.rmtree(out)
    os.makedirs(out)
    mesh = load_spot()

    report = symsphere.check(mesh)  # closed, manifold, genus 0, outward?
    print("check:", "ok" if report["ok"] else report["problems"])

    s = symsphere.parameterize(mesh)  # balance: 0 conformal ... 1 area-preserving
    print(
        f"parameterize: {s.sphere.shape[0]} vertices on the sphere, {s.measures['flips']} flips, "
        f"angle {s.measures['angle']:.3f}, area {s.measures['area']:.3f}"
    )
    s.save(os.path.join(out, "spot_sphere.ply"))  # what `symsphere param` writes

    r = s.remesh(level=4)  # a trimesh for a trimesh
    print(f"remesh: {type(r).__name__} with {n_faces(r)} faces")
    adaptive, info = symsphere.remesh(s, error="1%", return_report=True)  # within a measured Hausdorff bound
    print(f"adaptive remesh: {n_faces(adaptive)} faces, {info['hausdorff_pct']:.3f}% of the diagonal")

    g = s.geometry_image(error="1%")  # the smallest 2^k + 1 size within the bound, measured
    g.save(os.path.join(out, "spot_gim.exr"), preview=os.path.join(out, "spot_normals.png"))
    print(f"geometry image: {g.size}x{g.size}, error {g.report['error_pct']:.3f}% of the diagonal")
    back = symsphere.mesh_from_image(os.path.join(out, "spot_gim.exr"), kind="arrays")
    print(f"mesh from image: {len(back[0])} vertices, {len(back[1])} faces")

    symsphere.render(s, os.path.join(out, "chess.png"), kind="chessboard", width=320, height=240)
    print("pictures and outputs in", out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else os.path.join("out", "quickstart")))

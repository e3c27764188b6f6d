"""``symsphere morph A B [--sphere-a SA.ply] [--sphere-b SB_aligned.ply] -o DIR [--frames N] [--level K]``.

The two shapes are remeshed at one icosahedral level from their (aligned) spheres (the
``remesh_uniform`` filter) and blended (the ``morph_blend`` filter); the remeshes share their
faces, vertex ``i`` of one corresponding to vertex ``i`` of the other. DIR receives the ``N``
blended meshes ``frame_000.ply`` ... (``t = k / (N - 1)``, A to B, each carrying the icosphere
as its ``sphere``; B is first moved and scaled to A's centroid and RMS radius unless
``--keep-scale``), the animation ``morph.gif`` and the picture strip ``strip.png``
(chessboard of the shared sphere on each frame). Give B's sphere as written by
``symsphere align`` for a meaningful correspondence. DIR is written whole or not at all.
"""

from __future__ import annotations

import argparse
import os
import time

NAME = "morph"
HELP = "in-between meshes (shared connectivity) of two aligned shapes, with a GIF"
REMESH = "remesh_uniform"
BLEND = "morph_blend"
FRAME = (320, 240)  # default picture size of one frame: ten of them side by side make the strip


def configure(p: argparse.ArgumentParser) -> None:
    from toolkit.app.options import add_filter_options

    p.add_argument("mesh_a", metavar="A")
    p.add_argument("mesh_b", metavar="B")
    p.add_argument("--sphere-a", metavar="SA.ply", help="A's parameterization written by symsphere param")
    p.add_argument("--sphere-b", metavar="SB.ply", help="B's parameterization aligned to A's by symsphere align")
    p.add_argument("-o", "--output", required=True, metavar="DIR")
    p.add_argument("--frames", type=int, default=10, metavar="N", help="meshes written, A and B included (default 10)")
    add_filter_options(p, REMESH, ("level",))
    add_filter_options(p, "render", ("width", "height", "backend"), prefix="pictures: ")
    p.add_argument(
        "--keep-scale", action="store_true", help="blend B as it is, not moved and scaled to A's centroid and RMS radius"
    )
    p.add_argument("--force", action="store_true", help="replace DIR if symsphere wrote it")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from remesh.morph import frame_times
    from toolkit import registry
    from toolkit.app.inputs import mesh_with_sphere
    from toolkit.app.options import filter_params
    from toolkit.errors import FilterRuntimeError, ParamError
    from toolkit.execute import run_filter
    from toolkit.io import write_mesh
    from toolkit.io.atomic import atomic_folder
    from toolkit.io.paths import check_output_folder
    from toolkit.pictures.gif import strip, write_gif
    from toolkit.pictures.png import write_png
    from toolkit.pictures.renderer import check_frame, get_renderer, render_scene
    from toolkit.pictures.scenes import scene_for
    from toolkit.validate import problems, topology

    if not 2 <= args.frames <= 1000:
        raise ParamError(f"--frames {args.frames}: must be in [2, 1000]")
    remesh = filter_params(args, REMESH, where=NAME)
    pictures = filter_params(args, "render", where=NAME)
    width, height = pictures.get("width", FRAME[0]), pictures.get("height", FRAME[1])
    backend = pictures.get("backend", "auto")
    check_frame(width, height, backend="software" if backend == "software" else "open3d")
    check_output_folder("-o", args.output, [args.mesh_a, args.mesh_b, args.sphere_a, args.sphere_b], force=args.force)
    t0 = time.perf_counter()
    spec = registry.get(REMESH)
    level = remesh.get("level", spec.param("level").default)
    shapes = []
    for mesh_path, sphere_path in ((args.mesh_a, args.sphere_a), (args.mesh_b, args.sphere_b)):
        mesh, _ = mesh_with_sphere(mesh_path, sphere_path)
        out, _ = run_filter(spec, [mesh], {"level": level}, where=f"{os.path.basename(mesh_path)}: morph")
        shapes.append(out)
    ra, rb = shapes
    if not np.array_equal(ra.faces, rb.faces):
        raise FilterRuntimeError("morph: the two remeshes do not share their faces")
    found = problems(topology(ra))
    if found:
        raise FilterRuntimeError(f"morph: the shared connectivity is not closed genus 0: {found[0]}")
    sphere = ra.vertex_attrs["sphere"]
    blend_spec = registry.get(BLEND)
    renderer = get_renderer(backend)
    with atomic_folder(args.output, args.force) as tmp:
        pictures_out = []
        for k, t in enumerate(frame_times(args.frames)):
            frame, _ = run_filter(
                blend_spec, [ra, rb], {"t": float(t), "match_scale": not args.keep_scale}, where=f"{NAME}: frame {k}"
            )
            write_mesh(frame, os.path.join(tmp, f"frame_{k:03d}.ply"), force=True)
            scene = scene_for("chessboard", frame.vertices, ra.faces, sphere=sphere)
            pictures_out.append(render_scene(scene, width=width, height=height, renderer=renderer))
        write_gif(os.path.join(tmp, "morph.gif"), pictures_out + pictures_out[-2:0:-1])
        shown = np.unique(np.rint(np.linspace(0, args.frames - 1, min(args.frames, 10))).astype(int))
        write_png(os.path.join(tmp, "strip.png"), strip([pictures_out[k] for k in shown]))
    t = frame_times(args.frames)
    print(
        f"{os.path.basename(args.mesh_a)} -> {os.path.basename(args.mesh_b)}: {args.frames} frames "
        f"(t = {t[0]:g}..{t[-1]:g}) of {ra.n_faces} faces, closed genus 0, + morph.gif, strip.png, "
        f"{time.perf_counter() - t0:.2f} s -> {args.output}"
    )
    return 0

"""Small hostile inputs and requests cannot take unbounded memory: sizes are checked before allocation.

Each case runs the command in a child process under an address-space limit (``RLIMIT_AS``,
as ``ulimit -v`` sets it) or with a small ``SYMSPHERE_MEMORY_BUDGET`` and asserts exit 1, one
line on stderr naming the size and the estimate, nothing written and the inputs unchanged.
"""

import os
import resource
import shutil
import subprocess
import sys

import numpy as np
import pytest
from clirun import GB, REPO, refused


def write_exr(path, array):
    import OpenImageIO as oiio

    spec = oiio.ImageSpec(array.shape[1], array.shape[0], 3, oiio.HALF)
    spec.channelnames = ("P.X", "P.Y", "P.Z")
    spec.attribute("compression", "zip")
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec) and out.write_image(np.ascontiguousarray(array, np.float16))
    out.close()


# ------------------------------------------------------------------ geometry images
@pytest.mark.parametrize("sphere", [True, False])
def test_a_geometry_image_size_past_the_budget_is_refused_before_allocation(work, sphere):
    with_sphere = ["--sphere", "s.ply"] if sphere else []
    refused(
        ["gim", "a.ply", *with_sphere, "--size", 4097, "-o", "g.exr"],
        work,
        ["geometry image 4097x4097 needs an estimated", "over the memory budget", "address-space limit"],
        limit=3 * GB,
    )


def test_the_size_search_stops_at_the_budget_naming_the_size(work):
    refused(
        ["gim", "a.ply", "--sphere", "s.ply", "--error", "1e-9%", "--max-size", 8193, "-o", "g.exr"],
        work,
        ["geometry image 513x513 needs an estimated", "SYMSPHERE_MEMORY_BUDGET"],
        budget="300M",
    )


def test_the_budget_variable_is_checked(work):
    refused(
        ["gim", "a.ply", "--sphere", "s.ply", "--size", 9, "-o", "g.exr"],
        work,
        ["SYMSPHERE_MEMORY_BUDGET = 'lots'", "must be a number of bytes"],
        budget="lots",
    )


def test_the_image_memory_estimate_bounds_the_measured_peak(work):
    """The model behind the check is an upper bound: the peak growth of a 513² image stays below it."""
    from geometryimage.memory import image_memory

    # the peak of this process's own memory (VmHWM; ru_maxrss would start at the parent's size, which
    # Linux keeps across exec)
    script = (
        "from toolkit.io import read_mesh\nfrom filters.geometry_image import geometry_image\n"
        "def peak():\n    for line in open('/proc/self/status'):\n"
        "        if line.startswith('VmHWM:'):\n            return int(line.split()[1]) * 1024\n"
        "m = read_mesh('s.ply')\nr0 = peak()\n"
        "geometry_image(m.vertices, m.faces, m.vertex_attrs['sphere'], size=513)\n"
        "print(peak() - r0)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", script],
        cwd=work,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    grown = int(out.split()[-1])
    assert 0 < grown <= image_memory(513, 100_000, 129)


def test_an_exr_declaring_a_huge_image_is_refused_from_its_header(work):
    write_exr(work / "c.exr", np.zeros((8193, 8193, 3)))  # under 2 MB on disk, 8193² pixels declared
    refused(
        ["gim-mesh", "c.exr", "-o", "c.ply"],
        work,
        ["c.exr: image 8193x8193 with 3 channels needs an estimated", "over the memory budget"],
        limit=3 * GB,
    )


@pytest.mark.parametrize("kind, phrase", [("point", "hold the same position"), ("line", "rebuilt faces have zero area")])
def test_a_degenerate_geometry_image_is_refused(work, kind, phrase):
    a = np.zeros((65, 65, 3))
    if kind == "line":
        a[:, :, 0] = a[:, :, 1] = np.linspace(0.0, 1.0, 65)[None, :]
    write_exr(work / "d.exr", a)
    refused(["gim-mesh", "d.exr", "-o", "d.ply"], work, ["d.exr: ", phrase])


# ------------------------------------------------------------------ adaptive remesh
def test_an_unreachable_remesh_bound_stops_at_the_memory_budget(work):
    """Under a 2 GB address space the refinement stops before the split the budget cannot hold."""
    shutil.copy(REPO / "examples" / "spot.obj", work / "spot.obj")
    refused(
        ["remesh", "spot.obj", "--error", "1e-9%", "-o", "r.ply"],
        work,
        ["needs more than the", "leaf faces the memory budget", "address-space limit", "best error reached"],
        limit=2 * GB,
    )


# ------------------------------------------------------------------ symmetry plane
def needle_bipyramid(n_faces):
    """A bipyramid over a tiny ring: every face a needle as long as the shape, mirror symmetric in z = 0."""
    m = n_faces // 2
    t = 2 * np.pi * np.arange(m) / m
    V = np.vstack([np.column_stack([1e-3 * np.cos(t), 1e-3 * np.sin(t), np.zeros(m)]), [[0, 0, 1.0], [0, 0, -1.0]]])
    i = np.arange(m)
    j = (i + 1) % m
    F = np.vstack([np.column_stack([i, j, np.full(m, m)]), np.column_stack([j, i, np.full(m, m + 1)])])
    return V, F


def test_the_symmetry_sampling_of_needles_stays_small(work):
    """80k needle faces (each sampled at the 64-subdivision cap) fit a 1.5 GB address space; the plane is found."""
    V, F = needle_bipyramid(80_000)
    np.save(work / "v.npy", V)
    np.save(work / "f.npy", F)
    script = (
        "import numpy as np, resource\nfrom filters.symmetry_plane import symmetry_plane\n"
        "r = symmetry_plane(np.load('v.npy'), np.load('f.npy'))\nprint(r['asymmetry'], *r['normal'])\n"
    )
    env = {**os.environ, "PYTHONPATH": str(REPO), "OPENBLAS_NUM_THREADS": "2"}
    proc = subprocess.run(
        [sys.executable, "-c", script],
        cwd=work,
        env=env,
        preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_AS, (3 * GB // 2, 3 * GB // 2)),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-500:]
    asymmetry, *normal = map(float, proc.stdout.split())
    assert asymmetry < 0.05
    # every plane through the axis and the plane z = 0 are mirror planes of the bipyramid
    assert abs(normal[2]) > 0.99 or abs(normal[2]) < 0.05


def test_a_symmetry_grid_past_the_budget_is_refused(monkeypatch):
    from filters.symmetry_plane import symmetry_plane
    from toolkit.errors import ResourceLimitError

    V, F = needle_bipyramid(64)
    monkeypatch.setenv("SYMSPHERE_MEMORY_BUDGET", "64M")
    with pytest.raises(ResourceLimitError, match="symmetry plane on a 256³ voxel grid needs an estimated"):
        symmetry_plane(V, F, resolution=256)


def test_a_uniform_level_past_the_budget_is_refused_before_remeshing(work):
    refused(
        ["remesh", "a.ply", "--sphere", "s.ply", "--level", 8, "-o", "r.ply"],
        work,
        ["remesh_uniform: level 8 (1310720 faces) needs an estimated", "SYMSPHERE_MEMORY_BUDGET"],
        budget="500M",
    )


# ------------------------------------------------------------------ native readers
def test_an_isolated_native_call_cannot_allocate_past_its_memory_limit():
    """The child that runs a native reader gets the memory budget as an address-space limit."""
    from toolkit.native import ChildError, run_isolated

    with pytest.raises(ChildError, match="MemoryError"):
        run_isolated("numpy:empty", (2**30,), time_limit=60, memory_limit=2**30)  # 8 GiB asked, 1 GiB allowed
    assert run_isolated("numpy:zeros", (1000,), time_limit=60, memory_limit=2**30).shape == (1000,)

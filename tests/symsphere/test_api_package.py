"""The symsphere package itself: a lazy import, its public names, and the quickstart example running."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import symsphere
from toolkit.io import read_mesh

REPO = Path(__file__).resolve().parents[2]


def _python(code, cwd=REPO, *args):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    return subprocess.run(
        [sys.executable, *(["-c", code] if code else []), *args], capture_output=True, text=True, cwd=cwd, env=env, timeout=300
    )


def test_import_loads_no_numpy_and_no_toolkit():
    proc = _python(
        "import sys, symsphere; print(sorted(m for m in sys.modules if m.split('.')[0] in "
        "('numpy', 'toolkit', 'filters', 'remesh', 'geometryimage', 'open3d', 'pymeshlab', 'trimesh')))"
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


def test_public_names_resolve_and_unknown_ones_fail():
    for name in symsphere.__all__:
        assert getattr(symsphere, name) is not None
        assert name in dir(symsphere)
    assert symsphere.MeshValidationError.__module__ == "toolkit.errors"
    with pytest.raises(AttributeError, match="no attribute 'parametrize'"):
        symsphere.parametrize  # noqa: B018
    for name in (
        "parameterize",
        "remesh",
        "geometry_image",
        "check",
        "repair",
        "render",
        "compare",
        "report",
        "view",
        "run",
        "batch",
        "filters",
        "mesh_from_image",
    ):
        doc = getattr(symsphere, name).__doc__
        assert "Examples" in doc and "Returns" in doc, name


def test_outputs_in_other_kinds():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    mesh, source = symsphere.as_mesh((V, F))
    assert source.kind == "arrays" and np.array_equal(mesh.vertices, V)
    for kind in symsphere.KINDS:
        out = symsphere.to_kind(mesh, kind)
        back, _ = symsphere.as_mesh(out)
        assert np.array_equal(back.vertices, V) and np.array_equal(back.faces, F), kind


def test_quickstart_runs(tmp_path):
    out = tmp_path / "qs"
    proc = _python(None, tmp_path, str(REPO / "examples" / "quickstart.py"), str(out))
    assert proc.returncode == 0, proc.stderr
    assert "0 flips" in proc.stdout and "remesh: " in proc.stdout and "with 5120 faces" in proc.stdout
    sphere = read_mesh(str(out / "spot_sphere.ply"))
    assert np.allclose(np.linalg.norm(sphere.vertices, axis=1), 1.0)
    assert sorted(p.name for p in out.iterdir()) == ["chess.png", "spot_gim.exr", "spot_normals.png", "spot_sphere.ply"]

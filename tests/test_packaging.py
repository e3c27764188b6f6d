"""The released package: a wheel built from the tree installs in a clean venv and does the main job."""

from __future__ import annotations

import os
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _run(cmd, **kw):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, env=env, **kw)


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("dist")
    r = _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", out, REPO], cwd=out)
    assert r.returncode == 0, r.stderr[-2000:]
    (whl,) = out.glob("symsphere-*.whl")
    return whl


def test_wheel_holds_every_package_and_the_licence(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    tree = {
        p.relative_to(REPO).as_posix()
        for top in ("toolkit", "filters", "remesh", "geometryimage")
        for p in (REPO / top).rglob("*.py")
    }
    assert tree and tree <= set(names), sorted(tree - set(names))[:5]
    assert any(n.endswith(".dist-info/licenses/LICENSE") or n.endswith(".dist-info/LICENSE") for n in names)
    entry_points = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
    text = zipfile.ZipFile(wheel).read(entry_points).decode()
    assert "symsphere = toolkit.app.cli:main" in text and "spherical_parameterize = " in text


def test_wheel_installs_in_a_clean_venv_and_runs_the_report(wheel, tmp_path):
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    py = env_dir / "bin" / "python"
    r = _run([py, "-m", "pip", "install", "-q", wheel], cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    exe = env_dir / "bin" / "symsphere"
    r = _run([exe, "--help"], cwd=tmp_path)
    assert r.returncode == 0 and "report" in r.stdout, r.stderr[-2000:]
    out = tmp_path / "out"
    r = _run([exe, "report", REPO / "examples" / "spot.obj", "-o", out, "-q"], cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    # the installed package, not the tree, ran: its modules live in the clean venv
    r = _run([py, "-c", "import toolkit; print(toolkit.__file__)"], cwd=tmp_path)
    assert str(env_dir) in r.stdout
    html = (out / "report.html").read_text()
    assert "spot" in html and (out / "spot_sphere.ply").stat().st_size > 0

"""Shared fixtures: analytic meshes and access to the shared test corpus (../shared/meshes)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from toolkit import shapes
from toolkit.io import write_mesh

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("SYMSPHERE_MESHES", REPO.parent / "shared" / "meshes"))


def shared_manifest() -> list[dict]:
    """Entries of ../shared/meshes/manifest.json, or [] when the corpus is absent."""
    path = SHARED / "manifest.json"
    if not path.exists():
        return []
    return json.loads(path.read_text())


def shared_mesh(name: str) -> Path:
    """Path of a shared mesh by manifest name or file name; skips the test when absent."""
    for entry in shared_manifest():
        if name in (entry["name"], os.path.basename(entry["file"])):
            path = SHARED / entry["file"]
            if path.exists():
                return path
    pytest.skip(f"shared test mesh {name!r} not available (set SYMSPHERE_MESHES)")


def shared_entries(expect_prefix: str = "") -> list[dict]:
    return [e for e in shared_manifest() if e["expect"].startswith(expect_prefix)]


def squeezed_cap_mesh(level=5, cap=0.5, squeeze=1024.0):
    """Unit icosphere whose ``sphere`` squeezes the polar cap ``θ < cap`` ``squeeze`` times.

    Polar angle ``θ -> θ / squeeze`` on the cap, then linear up to ``π`` (monotone, so a
    bijection): the surface cap lands in a sphere cap of radius ``cap / squeeze``, and the
    ring just outside it is squeezed along the parallels, as thin limbs are in a real
    parameterization.
    """
    import numpy as np

    from toolkit.mesh import Mesh

    s = shapes.icosphere(level)
    v = s.vertices
    theta = np.arccos(np.clip(v[:, 2], -1, 1))
    t0 = cap / squeeze
    g = np.where(theta < cap, theta / squeeze, t0 + (theta - cap) * (np.pi - t0) / (np.pi - cap))
    rho = np.hypot(v[:, 0], v[:, 1])
    cos_phi = np.divide(v[:, 0], rho, out=np.ones_like(rho), where=rho > 0)
    sin_phi = np.divide(v[:, 1], rho, out=np.zeros_like(rho), where=rho > 0)
    sphere = np.stack([np.sin(g) * cos_phi, np.sin(g) * sin_phi, np.cos(g)], axis=1)
    return Mesh(v, s.faces, vertex_attrs={"sphere": sphere})


@pytest.fixture
def icosphere():
    return shapes.icosphere


@pytest.fixture
def sphere3():
    return shapes.icosphere(3)


@pytest.fixture
def ellipsoid():
    return shapes.ellipsoid


@pytest.fixture
def torus():
    return shapes.torus()


@pytest.fixture
def open_disc():
    return shapes.open_disc()


@pytest.fixture()
def work(tmp_path):
    """A folder with an ellipsoid ``a.ply`` and ``s.ply``, the same mesh carrying its exact parameterization."""
    m = shapes.ellipsoid((1.0, 0.7, 0.5), 2)
    write_mesh(m.replace(vertex_attrs={}), str(tmp_path / "a.ply"))
    write_mesh(m, str(tmp_path / "s.ply"))
    return tmp_path

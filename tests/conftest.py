"""Shared fixtures: analytic meshes and access to the shared test corpus (../shared/meshes)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from toolkit import shapes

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

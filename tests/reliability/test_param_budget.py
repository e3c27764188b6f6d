"""The spherical parameterization checks its memory estimate against the budget before its first stage."""

import subprocess
import sys

import numpy as np
import pytest
from clirun import REPO, refused

from toolkit.budget import parameterization_bytes
from toolkit.errors import ResourceLimitError


def test_a_parameterization_past_the_budget_is_refused_in_one_line(work):
    line = refused(
        ["param", "a.ply", "-o", "p.ply"],
        work,
        ["spherical_parameterize:", "faces needs an estimated", "over the memory budget", "SYMSPHERE_MEMORY_BUDGET"],
        budget="1M",
    )
    assert "decimate" in line  # even without the relaxation it would not fit: the message says what helps


def test_a_relaxation_past_the_budget_is_skipped_with_a_note(monkeypatch):
    """Between the two estimates the map is made without the relaxation: the paper stages' map, and a note naming the memory."""
    from filters.spherical_parameterize import spherical_parameterize
    from toolkit.shapes import ellipsoid

    m = ellipsoid((1.0, 0.7, 0.5), 2)
    n = len(m.faces)
    plain, relaxed = parameterization_bytes(n, False), parameterization_bytes(n, True)
    assert plain < relaxed
    S0, rep0 = spherical_parameterize(m.vertices, m.faces, relax_iterations=0)
    monkeypatch.setenv("SYMSPHERE_MEMORY_BUDGET", str(int(plain + relaxed) // 2))
    S, rep = spherical_parameterize(m.vertices, m.faces)
    assert rep["relax"] is None and rep0["relax"] is None
    notes = [note for note in rep["notes"] if note.startswith("sphere_relax: skipped")]
    assert len(notes) == 1 and "over the memory budget" in notes[0] and "SYMSPHERE_MEMORY_BUDGET" in notes[0]
    np.testing.assert_array_equal(S, S0)  # the same map as with the relaxation switched off
    assert rep["final"]["flips"] == 0


def test_the_check_runs_before_any_stage(monkeypatch):
    """Refused from the function too, before the symmetry plane (whose own grid check would name the grid)."""
    from filters.spherical_parameterize import spherical_parameterize
    from toolkit.shapes import ellipsoid

    m = ellipsoid((1.0, 0.7, 0.5), 2)
    monkeypatch.setenv("SYMSPHERE_MEMORY_BUDGET", "1M")
    with pytest.raises(ResourceLimitError, match=f"spherical_parameterize: {len(m.faces)} faces needs an estimated"):
        spherical_parameterize(m.vertices, m.faces)
    monkeypatch.setenv("SYMSPHERE_MEMORY_BUDGET", str(int(parameterization_bytes(len(m.faces), True)) + 1))
    S, rep = spherical_parameterize(m.vertices, m.faces)  # the estimate itself fits
    assert rep["final"]["flips"] == 0
    np.testing.assert_allclose(np.linalg.norm(S, axis=1), 1.0, atol=1e-9)


def test_the_estimate_bounds_the_measured_peak_on_the_compiled_path():
    """The model is an upper bound where the compiled Newton kernels load (from 20,000 faces)."""
    script = (
        "import numpy as np\nfrom toolkit.io import read_mesh\nfrom toolkit.shapes import subdivide_sphere\n"
        "from filters.spherical_parameterize import spherical_parameterize\n"
        "def peak():\n    for line in open('/proc/self/status'):\n"
        "        if line.startswith('VmHWM:'):\n            return int(line.split()[1]) * 1024\n"
        f"m = read_mesh({str(REPO / 'examples' / 'spot.obj')!r})\n"
        "V, F = subdivide_sphere(np.asarray(m.vertices), np.asarray(m.faces), project=False)\n"
        "r0 = peak()\nspherical_parameterize(V, F)\nprint(len(F), peak() - r0)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", script], cwd=REPO, capture_output=True, text=True, timeout=600, check=True
    ).stdout.split()
    faces, grown = int(out[0]), int(out[1])
    assert faces > 20_000
    assert 0 < grown <= parameterization_bytes(faces, relax=True)

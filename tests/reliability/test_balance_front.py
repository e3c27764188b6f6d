"""The balance front is monotone at its low end: a higher balance never raises the area distortion nor lowers the angle one.

Balance 0 takes the conformal route and a balance above it the relaxation from the default
refinement; the smallest balances keep the conformal end's map where the relaxed one has
more area distortion, so the two routes join without a step back on both measures.
"""

from pathlib import Path

import pytest

from filters.spherical_parameterize import spherical_parameterize
from toolkit.io import read_mesh
from toolkit.measures import distortion

SPOT = Path(__file__).resolve().parents[2] / "examples" / "spot.obj"


@pytest.fixture(scope="module")
def front():
    mesh = read_mesh(str(SPOT))
    out = {}
    for b in (0.0, 0.001, 0.01, 0.3):
        S, rep = spherical_parameterize(mesh.vertices, mesh.faces, balance=b, measure_stages=False, orient="none")
        out[b] = (distortion(mesh.vertices, mesh.faces, S), rep)
    return out


def test_spot_front_is_monotone_across_0_0001_001_03(front):
    balances = sorted(front)
    angles = [front[b][0]["angle"] for b in balances]
    areas = [front[b][0]["area"] for b in balances]
    assert angles == sorted(angles), angles
    assert areas == sorted(areas, reverse=True), areas
    assert all(front[b][0]["flips"] == 0 for b in balances)
    # the ends differ: the front is not flat
    assert areas[-1] < 0.5 * areas[0] and angles[-1] > 2 * angles[0]


def test_a_small_balance_that_kept_the_conformal_end_says_so(front):
    d0 = front[0.0][0]
    for b in (0.001, 0.01):
        d, rep = front[b]
        kept = [n for n in rep["notes"] if "conformal end's map is kept" in n]
        # either the relaxed map was kept (it has no more area distortion than the conformal end), or the
        # conformal end's map was, and the note says so
        assert (d["area"] <= d0["area"] and not kept) or (kept and d == d0), (b, d["area"], d0["area"], rep["notes"])

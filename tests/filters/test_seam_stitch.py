"""seam_stitch: moves only the band, never flips, smooths the seam."""

import numpy as np
import pytest

from filters.hemisphere_map import hemisphere_map
from filters.seam_stitch import FILTER, seam_stitch
from filters.symmetry_split import symmetry_split
from toolkit.measures import distortion
from toolkit.mesh import Mesh
from toolkit.shapes import ellipsoid
from toolkit.triangles import flipped_faces


def _hemi():
    m = ellipsoid((2.0, 1.0, 0.6), level=3)
    sp = symmetry_split(m.vertices, m.faces, point=np.zeros(3), normal=np.array([1.0, 0, 0]), mode="plane")
    hm = hemisphere_map(m.vertices, m.faces, face_half=sp["face_half"], seam_loop=sp["seam_loop"])
    return m, sp, hm


def test_only_band_moves_and_nothing_flips():
    m, sp, hm = _hemi()
    r = seam_stitch(m.vertices, m.faces, sphere=hm["sphere"], seam=sp["seam"], rings=3, sweeps=10)
    S = r["sphere"]
    assert r["flips"] == 0 and not flipped_faces(S, m.faces).any()
    assert np.allclose(np.linalg.norm(S, axis=1), 1)
    assert np.allclose(S[~r["band"]], hm["sphere"][~r["band"]])
    assert r["moved"] > 0
    # seam vertices are free to leave the equator
    assert np.abs(S[sp["seam"], 2]).max() > 1e-6
    # the band is the 3-ring neighbourhood: strictly more than the seam, less than everything
    assert sp["seam"].sum() < r["band"].sum() < len(S)


def test_stitching_reduces_angle_distortion_of_the_kinked_seam():
    m, sp, hm = _hemi()
    before = distortion(m.vertices, m.faces, hm["sphere"])["angle"]
    r = seam_stitch(m.vertices, m.faces, sphere=hm["sphere"], seam=sp["seam"])
    assert distortion(m.vertices, m.faces, r["sphere"])["angle"] < before


def test_zero_sweeps_is_identity_and_wrapper_matches_core():
    m, sp, hm = _hemi()
    r0 = seam_stitch(m.vertices, m.faces, sphere=hm["sphere"], seam=sp["seam"], sweeps=0)
    assert np.allclose(r0["sphere"], hm["sphere"])
    mesh = Mesh(m.vertices, m.faces, vertex_attrs={"sphere": hm["sphere"], "seam": sp["seam"]})
    out, rep = FILTER.run(mesh, rings=2, sweeps=3)
    r = seam_stitch(m.vertices, m.faces, sphere=hm["sphere"], seam=sp["seam"], rings=2, sweeps=3)
    assert np.array_equal(out.vertex_attrs["sphere"], r["sphere"])
    assert rep["flips"] == 0
    with pytest.raises(ValueError, match="rings"):
        seam_stitch(m.vertices, m.faces, sphere=hm["sphere"], seam=sp["seam"], rings=-1)

"""The geometry_image filter: error-bound size control, EXR export, the way back."""

import math
import os

import numpy as np
import pytest
from conftest import shared_mesh

from filters.geometry_image import FILTER, geometry_image
from filters.geometry_image_read import FILTER as READ
from toolkit.distance import hausdorff
from toolkit.errors import ParamError, PreconditionError
from toolkit.shapes import ellipsoid, icosphere
from toolkit.validate import topology

SAMPLES = 20_000


@pytest.fixture(scope="module")
def egg():
    return ellipsoid((2.0, 1.0, 0.5), 3)


def test_error_mode_meets_the_bound_and_grows_with_precision(egg):
    diag = egg.bbox_diagonal
    sizes = []
    for pct in (2.0, 0.2):
        out, rep = FILTER.run(egg, error=f"{pct}%", samples=SAMPLES)
        assert rep["error_met"] is True and rep["error"] <= pct / 100 * diag
        assert rep["tried_sizes"][-1] == rep["size"] and rep["tried_sizes"][0] == 3
        # independent re-measurement of the output mesh against the input
        again = hausdorff(egg.vertices, egg.faces, out.vertices, out.faces, samples=SAMPLES, seed=7)
        assert again["hausdorff"] <= pct / 100 * diag * 1.05
        assert rep["psnr"] == pytest.approx(20 * math.log10(diag / rep["rms"]))
        # the next smaller size really misses the bound
        if rep["size"] > 3:
            smaller = geometry_image(
                egg.vertices, egg.faces, egg.vertex_attrs["sphere"], size=(rep["size"] - 1) // 2 + 1, samples=SAMPLES
            )
            assert smaller.measured["hausdorff"] > pct / 100 * diag
        sizes.append(rep["size"])
    assert sizes[1] > sizes[0]


def test_output_is_the_rebuilt_mesh(egg):
    out, rep = FILTER.run(egg, size=17, samples=SAMPLES)
    n = 17
    assert rep["size"] == n and out.n_vertices == (n - 1) ** 2 + 2 and out.n_faces == 2 * (n - 1) ** 2
    t = topology(out)
    assert t.is_closed_genus0 and t.outward
    info = out.meta["geometry_image"]
    assert info["array"].shape == (n, n, 6) and info["array"].dtype == np.float32
    assert info["channels"] == ["P.X", "P.Y", "P.Z", "N.X", "N.Y", "N.Z"]
    assert info["source_fingerprint"] == egg.fingerprint and info["layout"] == "octahedral"
    a = info["array"]
    assert np.array_equal(a[0], a[0, ::-1]) and np.array_equal(a[:, -1], a[::-1, -1])
    # a valid parameterization comes with the output
    s, f = out.vertex_attrs["sphere"], out.faces
    assert (np.einsum("ij,ij->i", s[f[:, 0]], np.cross(s[f[:, 1]], s[f[:, 2]])) > 0).all()


def test_filter_matches_core(egg):
    out, rep = FILTER.run(egg, size=33, octahedral_map="radial", samples=SAMPLES)
    # the core's default error bound is the declared one, 0.5 % of the bounding-box diagonal
    core = geometry_image(egg.vertices, egg.faces, egg.vertex_attrs["sphere"], size=33, mapping="radial", samples=SAMPLES)
    assert np.array_equal(out.meta["geometry_image"]["array"], core.image)
    assert np.array_equal(out.vertices, core.vertices) and np.array_equal(out.faces, core.faces)
    assert rep["error"] == core.measured["hausdorff"] and rep["error_met"] == core.error_met


def test_exr_export_and_read_back(tmp_path, egg):
    coloured = egg.with_attrs(vertex={"color": 0.5 + 0.5 * egg.vertex_attrs["sphere"]})
    path = tmp_path / "egg.exr"
    out, rep = FILTER.run(coloured, size=17, path=str(path), samples=SAMPLES)
    assert rep["path"] == str(path) and os.listdir(tmp_path) == ["egg.exr"]
    back, rrep = READ.run(path=str(path))
    assert rrep["channels"] == ["P.X", "P.Y", "P.Z", "N.X", "N.Y", "N.Z", "color.R", "color.G", "color.B"]
    assert np.array_equal(back.vertices, out.vertices) and np.array_equal(back.faces, out.faces)
    for name in ("sphere", "normal", "color"):
        assert np.array_equal(back.vertex_attrs[name], out.vertex_attrs[name])
    info = back.meta["geometry_image"]
    assert info["error"]["hausdorff"] == rep["error"] and info["error"]["psnr"] == pytest.approx(rep["psnr"])
    assert info["bbox"] == pytest.approx([*egg.bbox[0], *egg.bbox[1]])
    assert info["source_fingerprint"] == coloured.fingerprint
    assert info["params"]["size"] == 17 and info["octahedral_map"] == "equal_area"


def test_the_diagonal_rule_is_recorded_and_the_fixed_pattern_stays_readable(tmp_path, egg):
    from geometryimage.exr import read_exr, write_exr
    from geometryimage.reconstruct import grid_topology, reconstruct

    out, rep = FILTER.run(egg, size=17, path=str(tmp_path / "s.exr"), samples=SAMPLES)
    array, channels, header = read_exr(str(tmp_path / "s.exr"))
    assert header["diagonal"] == "shorter" and out.meta["geometry_image"]["diagonal"] == "shorter"
    # the output mesh, the measured one and a reader's rebuild from the pixels alone are the same mesh
    assert np.array_equal(out.faces, reconstruct(array[:, :, :3], diagonal="shorter")[1])
    back, _ = READ.run(path=str(tmp_path / "s.exr"))
    assert np.array_equal(back.faces, out.faces)
    # the fixed pattern on request, and for an image without the key (written before the rule existed)
    fixed, _ = FILTER.run(egg, size=17, diagonal="fixed", samples=SAMPLES)
    assert fixed.meta["geometry_image"]["diagonal"] == "fixed"
    assert np.array_equal(fixed.faces, grid_topology(17)[0]) and not np.array_equal(fixed.faces, out.faces)
    old = {k: v for k, v in header.items() if k != "diagonal"}
    write_exr(tmp_path / "old.exr", array, channels, metadata={k: v for k, v in old.items() if k != "channels"})
    back, _ = READ.run(path=str(tmp_path / "old.exr"))
    assert np.array_equal(back.faces, grid_topology(17)[0])
    assert topology(back).is_closed_genus0 and topology(out).is_closed_genus0
    write_exr(tmp_path / "bad.exr", array, channels, metadata={**old, "diagonal": "longest"})
    with pytest.raises(Exception, match="diagonal"):
        READ.run(path=str(tmp_path / "bad.exr"))


def test_a_warped_image_whose_shorter_diagonals_would_flip_gets_the_octahedral_sphere(monkeypatch):
    from conftest import squeezed_cap_mesh

    import filters.geometry_image as gi
    from geometryimage.octahedral import grid_sphere
    from toolkit.triangles import flipped_faces

    m = squeezed_cap_mesh(level=4, squeeze=8.0)
    out, rep = FILTER.run(m, size=33, equalize="on", equalize_size=17, samples=SAMPLES)
    assert rep["equalize"]["used"] and flipped_faces(out.vertex_attrs["sphere"], out.faces).sum() == 0
    assert rep["diagonal"] == "shorter" and rep["sphere"] in ("warped", "octahedral")
    # pretend the warped points flip a shorter-diagonal face: the mesh keeps its diagonals and gets the
    # octahedral map's points as its sphere (what a reader of the EXR gets), which no diagonal flips
    monkeypatch.setattr(gi, "flipped_faces", lambda S, F: np.ones(len(F), bool))
    again, rep = FILTER.run(m, size=33, equalize="on", equalize_size=17, samples=SAMPLES)
    assert rep["diagonal"] == "shorter" and rep["sphere"] == "octahedral"
    assert np.array_equal(again.faces, out.faces)
    from geometryimage.reconstruct import grid_topology

    np.testing.assert_array_equal(again.vertex_attrs["sphere"], grid_sphere(33).reshape(-1, 3)[grid_topology(33)[2]])
    assert flipped_faces(again.vertex_attrs["sphere"], again.faces).sum() == 0


def test_half_pixels_are_measured_as_stored(tmp_path, egg):
    out, rep = FILTER.run(egg, size=17, pixel_type="half", path=str(tmp_path / "h.exr"), samples=SAMPLES)
    a = out.meta["geometry_image"]["array"]
    assert np.array_equal(a, a.astype(np.float16).astype(np.float32))
    back, _ = READ.run(path=str(tmp_path / "h.exr"))
    assert np.array_equal(back.vertices, out.vertices)


def test_scale_invariance():
    sizes = []
    for scale in (1e-3, 1e3):
        m = ellipsoid((2.0 * scale, 1.0 * scale, 0.5 * scale), 3)
        _, rep = FILTER.run(m, error="1%", samples=SAMPLES)
        sizes.append((rep["size"], rep["error_pct"]))
    assert sizes[0][0] == sizes[1][0]
    assert sizes[0][1] == pytest.approx(sizes[1][1], rel=1e-4)  # float32 storage and float32 BVH


def test_deterministic(egg):
    a, ra = FILTER.run(egg, error="1%", samples=SAMPLES)
    b, rb = FILTER.run(egg, error="1%", samples=SAMPLES)
    assert a.fingerprint == b.fingerprint and ra["error"] == rb["error"]


def test_bad_input(egg, tmp_path):
    with pytest.raises(PreconditionError, match="sphere"):
        FILTER.run(icosphere(2), size=9)
    with pytest.raises(ParamError, match="size = 100"):
        FILTER.run(egg, size=100)
    with pytest.raises(ParamError, match="max_size = 1000"):
        FILTER.run(egg, max_size=1000)
    with pytest.raises(ParamError, match="error"):
        FILTER.run(egg, error=0.0)
    with pytest.raises(ParamError, match="octahedral_map"):
        FILTER.run(egg, octahedral_map="cube")
    flipped = egg.with_attrs(vertex={"sphere": egg.vertex_attrs["sphere"] * [1, 1, -1]})
    with pytest.raises(PreconditionError, match="flipped"):
        FILTER.run(flipped, size=9)
    with pytest.raises(ParamError, match="not found"):
        READ.run(path=str(tmp_path / "none.exr"))


def test_unreachable_bound_is_reported_not_claimed(egg):
    out, rep = FILTER.run(egg, error="0.01%", max_size=9, samples=SAMPLES)
    assert rep["size"] == 9 and rep["error_met"] is False
    assert rep["error"] > 0.0001 * egg.bbox_diagonal
    assert rep["tried_sizes"] == [3, 5, 9]


def test_core_argument_checks(egg):
    v, f, s = egg.vertices, egg.faces, egg.vertex_attrs["sphere"]
    with pytest.raises(ValueError, match="error"):
        geometry_image(v, f, s, size=0, error=None)
    with pytest.raises(ValueError, match="size"):
        geometry_image(v, f, s, size=12, error=0.1)
    with pytest.raises(ValueError, match="pixel_type"):
        geometry_image(v, f, s, size=9, pixel_type="double")


@pytest.mark.slow
def test_shared_star_shaped_mesh(tmp_path):
    # trimesh__ballA is star-shaped about its centroid: central projection is a valid parameterization
    from toolkit.io import read_mesh

    mesh = read_mesh(str(shared_mesh("trimesh__ballA")))
    c = (mesh.face_areas[:, None] * mesh.vertices[mesh.faces].mean(axis=1)).sum(axis=0) / mesh.face_areas.sum()
    s = mesh.vertices - c
    mesh = mesh.with_attrs(vertex={"sphere": s / np.linalg.norm(s, axis=1, keepdims=True)})
    out, rep = FILTER.run(mesh, error="0.5%", path=str(tmp_path / "ball.exr"))
    assert rep["error_met"] and rep["error"] <= 0.005 * mesh.bbox_diagonal
    assert topology(out).is_closed_genus0 and topology(out).outward
    back, _ = READ.run(path=str(tmp_path / "ball.exr"))
    assert np.array_equal(back.vertices, out.vertices)


def test_existing_exr_needs_force(tmp_path):
    from toolkit.errors import MeshIOError
    from toolkit.shapes import ellipsoid

    mesh = ellipsoid((1.5, 1.0, 0.7), level=2)
    target = tmp_path / "g.exr"
    target.write_bytes(b"keep me")
    with pytest.raises(MeshIOError, match="output exists"):
        FILTER.run(mesh, size=9, path=str(target))
    assert target.read_bytes() == b"keep me"
    FILTER.run(mesh, size=9, path=str(target), force=True)
    assert target.read_bytes()[:4] == b"\x76\x2f\x31\x01"  # EXR magic

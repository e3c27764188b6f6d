"""The param / remesh / gim / gim-mesh commands end to end on small analytic meshes."""

import json

import numpy as np
import pytest

from toolkit import shapes
from toolkit.app.cli import main
from toolkit.io import read_mesh, write_mesh
from toolkit.triangles import flipped_faces
from toolkit.validate import topology


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("cmd")
    e = shapes.ellipsoid((1.6, 1.0, 0.7), level=3)
    write_mesh(e.replace(vertex_attrs={}), d / "ell.off")
    assert main(["param", str(d / "ell.off"), "-o", str(d / "ell_sphere.ply"), "--report", str(d / "r.json")]) == 0
    return d


def test_param_output_keeps_vertex_order_and_faces(files):
    src = read_mesh(files / "ell.off")
    s = read_mesh(files / "ell_sphere.ply")
    np.testing.assert_array_equal(s.faces, src.faces)
    np.testing.assert_allclose(np.linalg.norm(s.vertices, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(s.vertex_attrs["surface"], src.vertices, atol=1e-6)
    assert flipped_faces(s.vertices, s.faces).sum() == 0
    report = json.loads((files / "r.json").read_text())
    assert report["final"]["flips"] == 0
    assert report["seconds"]["total"] > 0 and set(report["stages"]) >= {"hemisphere_map"}
    assert report["refine"]["iterations_done"] >= 1 and report["conformal"] is None


def test_param_balance_zero_reports_the_conformal_rounds(files):
    out, rep = files / "ell_conformal.ply", files / "r0.json"
    assert main(["param", str(files / "ell.off"), "-o", str(out), "--report", str(rep), "--balance", "0"]) == 0
    report = json.loads(rep.read_text())
    assert report["conformal"]["rounds"] >= 1 and report["refine"] is None
    assert report["final"]["flips"] == 0 and "conformal_refine" in report["seconds"]
    default = json.loads((files / "r.json").read_text())
    assert report["final"]["angle"] < 0.5 * default["final"]["angle"]


def test_param_refuses_a_torus_in_one_line(tmp_path, capsys):
    write_mesh(shapes.torus(), tmp_path / "t.ply")
    assert main(["param", str(tmp_path / "t.ply"), "-o", str(tmp_path / "o.ply")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "genus 1" in err[0]
    assert not (tmp_path / "o.ply").exists()


def test_remesh_uniform_and_adaptive_reuse_the_sphere(files, tmp_path):
    assert (
        main(
            [
                "remesh",
                str(files / "ell.off"),
                "--sphere",
                str(files / "ell_sphere.ply"),
                "--level",
                "2",
                "-o",
                str(tmp_path / "u.ply"),
            ]
        )
        == 0
    )
    u = read_mesh(tmp_path / "u.ply")
    assert (u.n_faces, u.n_vertices) == (320, 162) and topology(u).is_closed_genus0
    assert (
        main(
            [
                "remesh",
                str(files / "ell.off"),
                "--sphere",
                str(files / "ell_sphere.ply"),
                "--error",
                "2%",
                "-o",
                str(tmp_path / "a.ply"),
                "--report",
                str(tmp_path / "a.json"),
            ]
        )
        == 0
    )
    rep = json.loads((tmp_path / "a.json").read_text())["remesh"]
    assert rep["error_met"] and rep["hausdorff"] <= rep["resolved_params"]["error"]
    assert topology(read_mesh(tmp_path / "a.ply")).is_closed_genus0


def test_remesh_and_gim_make_the_sampling_map_and_say_so(files, tmp_path):
    # without --sphere both commands parameterize with purpose 'sampling' (their report says so,
    # with the default map's measures beside it); --purpose distortion gives param's own map
    from filters.remesh_uniform import remesh_uniform
    from filters.spherical_parameterize import spherical_parameterize

    mesh = read_mesh(files / "ell.off")
    sampled, _ = spherical_parameterize(mesh.vertices, mesh.faces, purpose="sampling")
    for purpose in ([], ["--purpose", "distortion"]):
        out, rep = tmp_path / f"r{len(purpose)}.ply", tmp_path / f"r{len(purpose)}.json"
        args = ["remesh", str(files / "ell.off"), "--level", "2", "-o", str(out), "--report", str(rep)]
        assert main(args + purpose) == 0
        param = json.loads(rep.read_text())["parameterization"]
        assert param["params"]["purpose"] == ("distortion" if purpose else "sampling")
        assert (param["sampling"] is None) == bool(purpose)
    exr, rep = tmp_path / "g.exr", tmp_path / "g.json"
    assert main(["gim", str(files / "ell.off"), "--size", "33", "-o", str(exr), "--report", str(rep)]) == 0
    param = json.loads(rep.read_text())["parameterization"]
    assert param["params"]["purpose"] == "sampling"
    assert param["sampling"]["distortion_map"]["angle"] < param["final"]["angle"]
    # param writes the same map when asked for it, and its report says so
    out, rep = tmp_path / "s.ply", tmp_path / "s.json"
    assert main(["param", str(files / "ell.off"), "-o", str(out), "--report", str(rep), "--purpose", "sampling"]) == 0
    assert json.loads(rep.read_text())["sampling"]["signal"] > 0
    assert np.allclose(read_mesh(out).vertices, sampled, atol=1e-6)
    # the remesh written is the one of the sampling map
    written = read_mesh(tmp_path / "r0.ply")
    expected = remesh_uniform(mesh.vertices, mesh.faces, sphere=sampled, level=2)["vertices"]
    assert topology(written).is_closed_genus0 and np.allclose(written.vertices, expected, atol=1e-5)


def test_remesh_rejects_a_sphere_of_another_mesh(files, tmp_path, capsys):
    write_mesh(shapes.icosphere(2), tmp_path / "other.ply")
    assert (
        main(
            [
                "remesh",
                str(files / "ell.off"),
                "--sphere",
                str(tmp_path / "other.ply"),
                "--level",
                "1",
                "-o",
                str(tmp_path / "x.ply"),
            ]
        )
        == 1
    )
    assert "the sphere must come from this mesh" in capsys.readouterr().err


def test_gim_and_back(files, tmp_path):
    exr = tmp_path / "g.exr"
    assert (
        main(
            [
                "gim",
                str(files / "ell.off"),
                "--sphere",
                str(files / "ell_sphere.ply"),
                "--size",
                "33",
                "-o",
                str(exr),
                "--preview",
                str(tmp_path / "n.png"),
            ]
        )
        == 0
    )
    assert exr.exists() and (tmp_path / "n.png").exists()
    assert main(["gim-mesh", str(exr), "-o", str(tmp_path / "back.ply")]) == 0
    back = read_mesh(tmp_path / "back.ply")
    assert back.n_vertices == 32**2 + 2 and topology(back).is_closed_genus0


def test_gim_equalize_and_compression_options(files, tmp_path, capsys):
    from geometryimage.exr import read_exr

    exr = tmp_path / "w.exr"
    # a fixed size must still meet the default bound (0.5 %): 33² does for this ellipsoid's map, 17² does not
    assert (
        main(
            [
                "gim",
                str(files / "ell.off"),
                "--sphere",
                str(files / "ell_sphere.ply"),
                "--size",
                "33",
                "--equalize",
                "on",
                "--compression",
                "zstd",
                "-o",
                str(exr),
            ]
        )
        == 0
    )
    assert "sample grid equalized" in capsys.readouterr().out
    _, _, meta = read_exr(exr)
    assert meta["compression"].startswith("zstd") and meta["equalize"]["used"] is True


def test_bad_options_fail_before_any_work(files, tmp_path, capsys, monkeypatch):
    import toolkit.app.inputs as param_command

    def must_not_run(*args, **kwargs):
        raise AssertionError("the parameterization ran before the options were checked")

    monkeypatch.setattr(param_command, "mesh_with_sphere", must_not_run)
    assert main(["remesh", str(files / "ell.off"), "--level", "9", "-o", str(tmp_path / "x.ply")]) == 1
    assert "level = 9: must be <= 8" in capsys.readouterr().err
    assert main(["gim", str(files / "ell.off"), "--size", "100", "-o", str(tmp_path / "x.exr")]) == 1
    assert "must be 2^k + 1" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


@pytest.mark.slow
def test_gim_meets_the_bound_on_the_scorpion_retrying_only_if_needed(tmp_path, capsys):
    # Before the global relaxation (sphere_relax) the scorpion's default parameterization squeezed
    # legs and tail (best 1025² image at 0.86 %) and the command parameterized again at balance
    # 0.6; the relaxed default map now meets the bound by itself (measured: 513², 0.373 %). The
    # retry runs only when the first image misses, and then keeps the better of the two.
    from conftest import shared_mesh

    from geometryimage.exr import read_exr
    from geometryimage.reconstruct import reconstruct
    from toolkit.distance import hausdorff

    path = shared_mesh("odedstein__scorpion.obj")
    exr, rep = tmp_path / "s.exr", tmp_path / "s.json"
    assert main(["gim", str(path), "--error", "0.5%", "-o", str(exr), "--report", str(rep)]) == 0
    out = capsys.readouterr().out
    r = json.loads(rep.read_text())["geometry_image"]
    if "retry" in r:
        assert "parameterized again at balance" in out and r["retry"]["first_attempt"]["error_pct"] > 0.5
    assert r["error_met"] is True and r["error_pct"] <= 0.5
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.exr", "s.json"]  # no stray file
    # independent check of the file as written: rebuild and measure again (other seed)
    arr, channels, meta = read_exr(exr)
    assert meta["params"]["path"] == str(exr) and meta["error"]["met"] is True
    v, f, _ = reconstruct(arr[:, :, :3])
    src = read_mesh(path)
    again = hausdorff(src.vertices, src.faces, v, f, samples=50_000, seed=3)
    assert again["hausdorff"] <= 0.005 * src.bbox_diagonal * 1.05

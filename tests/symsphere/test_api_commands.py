"""Every `symsphere` command's job as one call of the symsphere package, checked against the command's output."""

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

import symsphere
from toolkit.app.cli import main
from toolkit.errors import MeshValidationError, ParamError, SymsphereError
from toolkit.io import read_mesh, write_mesh
from toolkit.mesh import Mesh
from toolkit.pictures import read_png
from toolkit.shapes import ellipsoid, icosphere, torus

REPO = Path(__file__).resolve().parents[2]
SPOT = str(REPO / "examples" / "spot.obj")


def cli(*argv):
    assert main([str(a) for a in argv]) == 0


def same_mesh(a: Mesh, b: Mesh, attrs=()):
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    for name in attrs:
        assert np.array_equal(a.vertex_attrs[name], b.vertex_attrs[name]), name


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("api")


@pytest.fixture(scope="module")
def spot_map():
    return symsphere.parameterize(SPOT)


@pytest.fixture(scope="module")
def cli_sphere(work):
    """`symsphere param spot.obj -o S.ply`, run once for the module."""
    cli("param", SPOT, "-o", work / "cli_sphere.ply", "-q")
    return work / "cli_sphere.ply"


@pytest.fixture(scope="module")
def small(work):
    """A small closed genus-0 mesh file (an ellipsoid, 320 faces) for the costly commands."""
    m = ellipsoid((1.0, 0.7, 0.5), 2)
    path = work / "ell.ply"
    write_mesh(m.replace(vertex_attrs={}), str(path))
    return path


def test_param_writes_the_same_sphere_bit_for_bit(work, spot_map, cli_sphere):
    spot_map.save(work / "api_sphere.ply")
    assert (work / "api_sphere.ply").read_bytes() == cli_sphere.read_bytes()
    assert np.array_equal(read_mesh(str(cli_sphere)).vertices, spot_map.sphere)
    with pytest.raises(SymsphereError, match="refusing|input"):  # never over the input
        spot_map.save(SPOT, force=True)


def test_remesh_uniform_and_adaptive_match_the_cli(work, spot_map, cli_sphere):
    cli("remesh", SPOT, "--level", 4, "-o", work / "r4.ply")
    same_mesh(symsphere.remesh(SPOT, level=4), read_mesh(str(work / "r4.ply")))
    # the command's map is the sampling map, not parameterize's default: reused, it remeshes the same
    sampled = symsphere.parameterize(SPOT, purpose="sampling")
    assert sampled.report["sampling"]["distortion_map"]["angle"] == spot_map.measures["angle"]
    same_mesh(sampled.remesh(level=4), read_mesh(str(work / "r4.ply")))
    assert not np.array_equal(spot_map.remesh(level=4).vertices, sampled.remesh(level=4).vertices)
    cli("remesh", SPOT, "--sphere", cli_sphere, "--error", "2%", "-o", work / "ra.ply")
    adaptive, rep = symsphere.remesh(SPOT, sphere=cli_sphere, error="2%", return_report=True)
    same_mesh(adaptive, read_mesh(str(work / "ra.ply")))
    assert rep["hausdorff_pct"] <= 2.0


def test_gim_and_gim_mesh_match_the_cli(work, spot_map, cli_sphere):
    from geometryimage.exr import read_exr

    cli("gim", SPOT, "--sphere", cli_sphere, "--size", 65, "-o", work / "cli.exr", "-q")
    g = symsphere.geometry_image(SPOT, sphere=cli_sphere, size=65)
    g.save(work / "api.exr", preview=work / "api.png")
    a, ca, _ = read_exr(str(work / "cli.exr"))
    b, cb, _ = read_exr(str(work / "api.exr"))
    assert ca == cb == g.channels and np.array_equal(a, b) and np.array_equal(b, g.image)
    assert read_png(str(work / "api.png")).shape[:2] == (65, 65)
    assert g.report["path"] == str(work / "api.exr")
    info = symsphere.view(spot_map, gim=g, screenshot=work / "gim_view.png", backend="pictures", width=600, height=200)
    assert info["structures"] == ["model", "sphere", "gim"]
    with pytest.raises(ParamError, match="was not saved"):
        symsphere.view(spot_map, gim=symsphere.geometry_image(spot_map, size=9), screenshot=work / "x.png")
    cli("gim-mesh", work / "cli.exr", "-o", work / "gim_mesh.ply")
    rebuilt = read_mesh(str(work / "gim_mesh.ply"))
    same_mesh(symsphere.mesh_from_image(work / "cli.exr"), rebuilt)
    assert rebuilt.n_vertices == 64**2 + 2 and symsphere.check(rebuilt)["ok"]
    V, F = symsphere.mesh_from_image(g.image, kind="arrays")  # a bare array: P and N channels first
    assert np.array_equal(V, rebuilt.vertices) and np.array_equal(F, rebuilt.faces)


def test_gim_by_error_is_met_and_measured(spot_map):
    g = spot_map.geometry_image(error="1%")
    assert g.report["error_met"] and g.report["error_pct"] <= 1.0
    assert g.size in g.report["tried_sizes"]
    with pytest.raises(SymsphereError, match=r"no size up to max_size = 9 meets the bound"):
        spot_map.geometry_image(error="0.01%", max_size=9)
    with pytest.raises(ParamError, match="not with --sphere"):
        symsphere.geometry_image(spot_map, balance=0.5)


def test_check_matches_the_cli_json(capsys, tmp_path):
    cli("check", SPOT, "--json")
    assert json.loads(capsys.readouterr().out) == json.loads(json.dumps(symsphere.check(SPOT), default=str))
    t = torus()
    write_mesh(t, str(tmp_path / "torus.ply"))
    assert main(["check", str(tmp_path / "torus.ply"), "--json"]) == 1
    expected = json.loads(capsys.readouterr().out)
    found = symsphere.check((t.vertices, t.faces))
    assert not found["ok"] and found["problems"] == expected["problems"] == ["not genus 0: genus 1 (Euler characteristic 0)"]


def test_repair_welds_a_soup_as_the_cli_does(tmp_path):
    m = icosphere(2)
    soup = Mesh(np.asarray(m.vertices)[m.faces].reshape(-1, 3), np.arange(3 * m.n_faces).reshape(-1, 3))
    write_mesh(soup, str(tmp_path / "soup.stl"))
    cli("repair", tmp_path / "soup.stl", "-o", tmp_path / "fixed.ply")
    fixed = read_mesh(str(tmp_path / "fixed.ply"))
    same_mesh(symsphere.repair(tmp_path / "soup.stl"), fixed)
    V, F = symsphere.repair((soup.vertices, soup.faces))
    assert np.array_equal(F, fixed.faces) and np.allclose(V, fixed.vertices)  # the STL stores float32
    assert len(V) == 162 and symsphere.check((V, F))["ok"]


def test_render_draws_the_cli_picture(work, spot_map, cli_sphere):
    args = ("--kind", "chessboard", "--width", 96, "--height", 72, "--backend", "software")
    cli("render", SPOT, "--sphere", cli_sphere, "-o", work / "cli_chess.png", *args)
    info = symsphere.render(
        SPOT, work / "api_chess.png", sphere=cli_sphere, kind="chessboard", width=96, height=72, backend="software"
    )
    assert info["width"] == 96
    assert np.array_equal(read_png(str(work / "cli_chess.png")), read_png(str(work / "api_chess.png")))
    symsphere.render(spot_map, work / "map_chess.png", kind="chessboard", width=96, height=72, backend="software")
    diff = np.abs(read_png(str(work / "map_chess.png")).astype(int) - read_png(str(work / "api_chess.png")))
    assert (diff.sum(axis=2) > 30).mean() < 0.002  # the in-memory map, before the file's renormalisation
    with pytest.raises(ParamError, match="must be a .png file"):
        symsphere.render(spot_map, work / "x.jpg")


def test_compare_matches_the_cli(small, tmp_path, capsys):
    cli("compare", small, "--methods", "symmetry,choi", "-o", tmp_path / "cli", "--no-pictures", "-q")
    table = capsys.readouterr().out
    result = symsphere.compare(small, "symmetry,choi", out_dir=tmp_path / "api", pictures=False)
    assert [r["flips"] for r in result["rows"]] == [0, 0]
    for name in ("ell_symmetry_sphere.ply", "ell_choi_sphere.ply"):
        assert (tmp_path / "cli" / name).read_bytes() == (tmp_path / "api" / name).read_bytes()
    for row in result["rows"]:
        assert f"{row['angle']:.4f}" in table and f"{row['area']:.4f}" in table
    with pytest.raises(SymsphereError, match="output exists"):
        symsphere.compare(small, "choi", out_dir=tmp_path / "api")


def test_report_matches_the_cli(small, tmp_path):
    args = ("--no-geometry-image", "--width", 64, "--height", 48, "--level", 2, "-q")
    cli("report", small, "-o", tmp_path / "cli", *args)
    result = symsphere.report(small, tmp_path / "api", remesh_level=2, geometry_image=False, width=64, height=48)
    assert result["html"] == str(tmp_path / "api" / "report.html")
    for name in ("ell_sphere.ply", "ell_remesh2.ply"):
        assert (tmp_path / "cli" / name).read_bytes() == (tmp_path / "api" / name).read_bytes()
    m = read_mesh(str(small))
    memory = symsphere.report(
        (m.vertices, m.faces), tmp_path / "mem", name="ell", remesh_level=2, geometry_image=False, width=64, height=48
    )
    same_mesh(read_mesh(os.path.join(memory["folder"], "ell_remesh2.ply")), read_mesh(str(tmp_path / "cli" / "ell_remesh2.ply")))
    s = symsphere.parameterize(small, balance=0.6)
    mapped = symsphere.report(s, tmp_path / "map", remesh_level=1, geometry_image=False, width=64, height=48)
    assert any("already carries a 'sphere'" in note for note in mapped["notes"])  # the map is used, not recomputed
    kept = read_mesh(os.path.join(mapped["folder"], "ell_sphere.ply")).vertex_attrs["sphere"]
    assert np.array_equal(kept, s.sphere)


def _graph(folder: Path, mesh: Path) -> Path:
    folder.mkdir()
    shutil.copy(mesh, folder / "in.ply")
    text = (REPO / "tests" / "graphs" / "batch_parameterize.toml").read_text().replace("input.ply", "in.ply")
    (folder / "g.toml").write_text(text)
    return folder / "g.toml"


def test_run_with_overrides_matches_the_cli(small, tmp_path):
    g_cli, g_api = _graph(tmp_path / "cli", small), _graph(tmp_path / "api", small)
    cli("run", g_cli, "--set", "param.balance=0.8", "-q")
    res = symsphere.run(g_api, param={"balance": 0.8})
    assert (tmp_path / "cli" / "sphere.ply").read_bytes() == (tmp_path / "api" / "sphere.ply").read_bytes()
    assert res.reports["param"]["written_params"]["balance"] == 0.8
    same = symsphere.run(g_api, force=True, **{"param.balance": 0.8})
    assert np.array_equal(same.mesh("param").vertex_attrs["sphere"], res.mesh("param").vertex_attrs["sphere"])
    with pytest.raises(SymsphereError, match="unknown node 'parm'; did you mean 'param'"):
        symsphere.run(g_api, parm__balance=0.5)


def test_batch_matches_the_cli(small, tmp_path):
    graph = REPO / "tests" / "graphs" / "batch_parameterize.toml"
    cli("batch", graph, small, "-o", tmp_path / "cli", "--workers", 1, "-q", "--set", "param.balance=0.5")
    summary = symsphere.batch(graph, [small], tmp_path / "api", workers=1, param__balance=0.5)
    assert summary.ok and summary.counts["done"] == 1
    assert (tmp_path / "cli" / "ell" / "sphere.ply").read_bytes() == (tmp_path / "api" / "ell" / "sphere.ply").read_bytes()


def test_filters_and_show_match_the_cli(capsys):
    cli("filters")
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln and not ln.startswith("(")]
    specs = symsphere.filters()
    assert [ln.split()[0] for ln in lines] == [s.id for s in specs]
    assert all(ln.split(None, 2)[1] == s.category and ln.endswith(s.summary) for ln, s in zip(lines, specs))
    cli("filters", "show", "remesh_uniform")
    assert capsys.readouterr().out == symsphere.filter_help("remesh_uniform") + "\n"
    with pytest.raises(SymsphereError, match="unknown type 'remesh_unifrom'; did you mean 'remesh_uniform'"):
        symsphere.filter_help("remesh_unifrom")


def test_docs_match_the_cli(tmp_path):
    cli("docs", "build", "--folder", tmp_path / "cli")
    written = symsphere.docs(tmp_path / "api")
    assert sorted(os.listdir(tmp_path / "cli")) == sorted(os.path.basename(p) for p in written)
    for name in os.listdir(tmp_path / "cli"):
        assert (tmp_path / "cli" / name).read_bytes() == (tmp_path / "api" / name).read_bytes()
    assert symsphere.docs(tmp_path / "api", check=True) == []
    first = sorted(os.listdir(tmp_path / "api"))[0]
    (tmp_path / "api" / first).write_text("stale\n")
    with pytest.raises(SymsphereError, match=r"^1 generated doc page\(s\) are stale"):
        symsphere.docs(tmp_path / "api", check=True)


def test_view_screenshot_matches_the_cli(small, tmp_path):
    m = read_mesh(str(small))
    sphere = tmp_path / "s.ply"
    write_mesh(m.with_attrs(vertex={"sphere": np.asarray(m.vertices) / np.linalg.norm(m.vertices, axis=1)[:, None]}), str(sphere))
    args = ("--width", 480, "--height", 160, "--backend", "pictures", "--show", "area")
    cli("view", small, "--sphere", sphere, "--screenshot", tmp_path / "cli.png", *args)
    info = symsphere.view(small, sphere, screenshot=tmp_path / "api.png", width=480, height=160, backend="pictures", show="area")
    assert info["structures"] == ["model", "sphere"]
    assert np.array_equal(read_png(str(tmp_path / "cli.png")), read_png(str(tmp_path / "api.png")))
    with pytest.raises(MeshValidationError, match=r"^mesh: input 'mesh': not genus 0"):
        t = torus()
        symsphere.view((t.vertices, t.faces), screenshot=tmp_path / "t.png", backend="pictures")
    assert not (tmp_path / "t.png").exists()


@pytest.mark.parametrize(
    "argv, call",
    [
        (
            ["gim", "{m}", "--error", "0.01%", "--max-size", "9", "-q"],
            lambda m: symsphere.geometry_image(m, error="0.01%", max_size=9),
        ),  # the retry at balance 0.6 too
        (["remesh", "{m}", "--error", "0.01%", "--max-level", "2"], lambda m: symsphere.remesh(m, error="0.01%", max_level=2)),
        (["param", "{m}", "--balance", "1.5"], lambda m: symsphere.parameterize(m, balance=1.5)),
        (["remesh", "{m}", "--level", "99"], lambda m: symsphere.remesh(m, level=99)),
    ],
)
def test_failures_raise_the_cli_line(small, tmp_path, capsys, argv, call):
    out = tmp_path / ("o.exr" if argv[0] == "gim" else "o.ply")
    assert main([a.format(m=small) for a in argv] + ["-o", str(out)]) in (1, 2)
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    with pytest.raises(SymsphereError) as exc:
        call(str(small))
    name = type(exc.value).__name__
    assert err == [f"{'error' if name == 'SymsphereError' else name}: {exc.value}"]  # the command's one line
    assert not out.exists()


def test_progress_lines_as_the_command_prints_them(small, capsys):
    symsphere.parameterize(small, progress=True)
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].startswith("ell.ply: param:") and lines[-1].startswith("ell.ply: param: done in")
    seen = []
    symsphere.parameterize(small, progress=lambda fraction, stage: seen.append((fraction, stage)))
    assert seen and all(0.0 <= f <= 1.0 for f, _ in seen) and [f for f, _ in seen] == sorted(f for f, _ in seen)

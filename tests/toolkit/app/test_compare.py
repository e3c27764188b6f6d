"""symsphere compare: one row per method, recomputable from the written spheres; failures stay in their row."""

import json

import numpy as np
import pytest

from toolkit import registry, shapes
from toolkit.app import compare as compare_mod
from toolkit.app.cli import main
from toolkit.errors import GraphError, MeshValidationError
from toolkit.io import read_mesh, write_mesh
from toolkit.measures import distortion

FAST = {"saba": {"iterations": 30}}


@pytest.fixture(scope="module")
def ell(tmp_path_factory):
    d = tmp_path_factory.mktemp("cmp")
    write_mesh(shapes.ellipsoid((1.6, 1.0, 0.7), level=2).replace(vertex_attrs={}), d / "ell.off")
    return d


def test_cli_table_and_rows_recomputed_from_the_written_spheres(ell, capsys):
    out = ell / "out"
    code = main(
        [
            "compare",
            str(ell / "ell.off"),
            "--methods",
            "symmetry,zayer,saba,choi",
            "-o",
            str(out),
            "-q",
            "--saba-iterations",
            "30",
            "--width",
            "160",
            "--height",
            "120",
        ]
    )
    assert code == 0
    text = capsys.readouterr().out
    for name in ("symmetry", "zayer", "saba", "choi"):
        assert name in text
    rows = json.loads((out / "compare.json").read_text())["rows"]
    src = read_mesh(ell / "ell.off")
    assert [r["method"] for r in rows] == ["symmetry", "zayer", "saba", "choi"]
    for r in rows:
        s = read_mesh(out / r["file"])
        np.testing.assert_array_equal(s.faces, src.faces)
        m = distortion(src.vertices, src.faces, s.vertices)
        for key in ("angle", "area", "stretch_l2"):
            assert r[key] == pytest.approx(m[key], rel=1e-5, abs=1e-7)
        assert r["flips"] == m["flips"] == 0 and r["seconds"] > 0
    page = (out / "compare.html").read_text()
    for r in rows:
        assert f"{r['method']}_chessboard.png" in page and (out / f"{r['method']}_area.png").exists()


def test_a_failing_method_does_not_stop_the_others(ell, monkeypatch):
    spec = registry.get("zayer_curvilinear")

    def boom(*args, **kwargs):
        raise RuntimeError("solver exploded")

    monkeypatch.setattr(spec, "fn", boom)
    result = compare_mod.compare(str(ell / "ell.off"), "choi,zayer,saba", params=FAST)
    rows = {r["method"]: r for r in result["rows"]}
    assert "solver exploded" in rows["zayer"]["error"] and rows["zayer"]["angle"] is None
    assert rows["choi"]["error"] is None and rows["saba"]["error"] is None
    assert rows["saba"]["flips"] == 0
    table = compare_mod.format_table(result["rows"])
    assert "solver exploded" in table.splitlines()[2]


def test_the_cli_exits_1_when_a_method_failed(ell, monkeypatch, capsys):
    monkeypatch.setattr(registry.get("choi_conformal"), "fn", lambda *a, **k: 1 / 0)
    code = main(["compare", str(ell / "ell.off"), "--methods", "choi,zayer", "-q"])
    assert code == 1
    out = capsys.readouterr().out
    assert "ZeroDivisionError" in out and "zayer" in out


def test_bad_input_exits_1_with_nothing_written(tmp_path, capsys):
    write_mesh(shapes.torus(), tmp_path / "t.ply")
    out = tmp_path / "out"
    assert main(["compare", str(tmp_path / "t.ply"), "-o", str(out), "-q"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("MeshValidationError")
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["t.ply"]
    with pytest.raises(MeshValidationError):
        compare_mod.compare(shapes.torus(), "choi")


def test_unknown_method_is_one_line_with_a_suggestion(ell, capsys):
    assert main(["compare", str(ell / "ell.off"), "--methods", "choi,zayr"]) == 1
    err = capsys.readouterr().err
    assert "zayr" in err and "did you mean 'zayer'" in err
    with pytest.raises(GraphError, match="does not produce"):
        compare_mod.resolve_methods(["symmetry_plane"])


def test_flipped_map_is_not_written_without_allow_flips(ell, monkeypatch):
    spec = registry.get("choi_conformal")
    real = spec.fn

    def mirrored(mesh, p, progress):
        out, rep = real(mesh, p, progress)
        S = np.array(out.vertex_attrs["sphere"])
        S[:, 0] = -S[:, 0]  # every face reversed
        return out.with_attrs(vertex={"sphere": S}), rep

    monkeypatch.setattr(spec, "fn", mirrored)
    result = compare_mod.compare(str(ell / "ell.off"), "choi", out_dir=str(ell / "flipped"), pictures=False)
    row = result["rows"][0]
    assert row["flips"] > 0 and row["file"] is None and "allow" in row["note"]
    result = compare_mod.compare(
        str(ell / "ell.off"), "choi", out_dir=str(ell / "flipped"), force=True, pictures=False, allow_flips=True
    )
    assert result["rows"][0]["file"] is not None

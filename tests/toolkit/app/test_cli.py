import json
import os
import subprocess
import sys

import pytest
from conftest import SHARED, shared_entries, shared_mesh

from toolkit import shapes
from toolkit.app.cli import main
from toolkit.io import read_mesh, write_mesh
from toolkit.validate import topology


def test_check_ok_and_failures(tmp_path, capsys):
    write_mesh(shapes.icosphere(2), tmp_path / "ball.ply")
    write_mesh(shapes.torus(), tmp_path / "ring.ply")
    assert main(["check", str(tmp_path / "ball.ply")]) == 0
    assert "ball.ply: ok: closed genus 0" in capsys.readouterr().out
    assert main(["check", str(tmp_path / "ring.ply")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["ring.ply: not genus 0: genus 1 (Euler characteristic 0)"]


def test_check_json(tmp_path, capsys):
    write_mesh(shapes.open_disc(), tmp_path / "disc.ply")
    assert main(["check", "--json", str(tmp_path / "disc.ply")]) == 1
    data = json.loads(capsys.readouterr().out)
    assert data["topology"]["n_boundary_loops"] == 1 and not data["ok"]


def test_repair_flips_inward_mesh(tmp_path, capsys):
    s = shapes.icosphere(2)
    write_mesh(s.replace(faces=s.faces[:, ::-1]), tmp_path / "in.ply")
    before = (tmp_path / "in.ply").read_bytes()
    assert main(["check", str(tmp_path / "in.ply")]) == 1
    assert main(["repair", str(tmp_path / "in.ply"), "-o", str(tmp_path / "out.ply")]) == 0
    assert "flipped inward faces 320" in capsys.readouterr().out
    assert topology(read_mesh(tmp_path / "out.ply")).is_closed_genus0
    assert (tmp_path / "in.ply").read_bytes() == before
    assert main(["repair", str(tmp_path / "in.ply"), "-o", str(tmp_path / "out.ply")]) == 1  # exists, no --force
    assert "output exists" in capsys.readouterr().err


def test_run_with_set_override(tmp_path, capsys):
    write_mesh(shapes.icosphere(1), tmp_path / "ball.ply")
    (tmp_path / "g.toml").write_text(
        '[[node]]\nid = "scan"\ntype = "read"\nparams = { path = "ball.ply" }\n'
        '[[node]]\nid = "save"\ntype = "write"\ninputs = ["scan"]\nparams = { path = "o.ply" }\n'
    )
    assert main(["run", str(tmp_path / "g.toml"), "--set", "save.path=o2.ply", "-q"]) == 0
    assert (tmp_path / "o2.ply").exists() and not (tmp_path / "o.ply").exists()
    assert main(["run", str(tmp_path / "g.toml"), "--set", "save.pth=o3.ply", "-q"]) == 1
    assert "unknown parameter 'pth'; did you mean 'path'" in capsys.readouterr().err


def test_filters_list_and_show(capsys):
    assert main(["filters"]) == 0
    out = capsys.readouterr().out
    assert "mesh_repair" in out and "read" in out
    assert main(["filters", "show", "mesh_repair"]) == 0
    assert "max_hole_edges" in capsys.readouterr().out
    assert main(["filters", "show", "mesh_repiar"]) == 1
    assert "did you mean 'mesh_repair'" in capsys.readouterr().err


def test_cli_errors_have_no_traceback(tmp_path):
    (tmp_path / "bad.ply").write_bytes(b"garbage")
    proc = subprocess.run(
        [sys.executable, "-m", "toolkit.app.cli", "check", str(tmp_path / "bad.ply")],
        capture_output=True,
        text=True,
        env={**os.environ, "SYMSPHERE_DEBUG": ""},
    )
    assert proc.returncode == 1
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.slow
@pytest.mark.skipif(not SHARED.exists(), reason="shared corpus absent")
def test_every_shared_mesh_gets_its_expected_outcome(tmp_path, capsys):
    """The manifest's `expect` for all 36 files: check passes / flags / repair fixes / rejects."""
    for entry in shared_entries():
        path = str(shared_mesh(entry["name"]))
        code = main(["check", path])
        out = capsys.readouterr()
        expect = entry["expect"]
        if expect in ("genus0", "genus0-coincident-vertices"):
            assert code == 0, (entry["name"], out.err)
        elif expect == "genus0-inward":
            assert code == 1 and "inward" in out.err
            assert main(["repair", path, "-o", str(tmp_path / f"{entry['name']}.ply")]) == 0
        elif expect == "repairable":
            assert code == 1
            assert main(["repair", path, "-o", str(tmp_path / f"{entry['name']}.ply")]) == 0, entry["name"]
            assert topology(read_mesh(tmp_path / f"{entry['name']}.ply")).is_closed_genus0
        else:
            assert expect == "reject"
            assert code == 1 and out.err.strip(), entry["name"]
            assert "Traceback" not in out.err
            lines = out.err.strip().splitlines()
            assert all(line.startswith(os.path.basename(path)) for line in lines)
            assert any(ch.isdigit() for ch in out.err)  # names a count
            assert main(["repair", path, "-o", str(tmp_path / f"{entry['name']}.ply")]) == 1
        capsys.readouterr()

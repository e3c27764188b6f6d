"""Hostile but fair use of the commands' outputs: inputs are never destroyed, a killed run leaves nothing.

Each case asserts the exit code, a one-line message, that the input is byte-identical
afterwards and that nothing was written.
"""

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from toolkit.app.cli import main
from toolkit.io import write_mesh
from toolkit.shapes import ellipsoid

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture()
def work(tmp_path):
    m = ellipsoid((1.0, 0.7, 0.5), 2)
    write_mesh(m.replace(vertex_attrs={}), str(tmp_path / "a.ply"))
    write_mesh(m, str(tmp_path / "s.ply"))  # carries its exact parameterization
    (tmp_path / "g.toml").write_text(
        'schema = 1\n[[node]]\nid = "scan"\ntype = "read"\nparams = { path = "a.ply" }\n'
        '[[node]]\nid = "save"\ntype = "write"\ninputs = ["scan"]\nparams = { path = "out.ply" }\n'
    )
    return tmp_path


def _snapshot(folder):
    return {p.name: p.read_bytes() if p.is_file() else None for p in folder.iterdir()}


PROGRESS = re.compile(r"^\S+: (param|gim): (\s*\d+% |done in )")  # progress lines on a non-terminal


def _fails(argv, capsys, match):
    code = main([str(a) for a in argv])
    lines = [line for line in capsys.readouterr().err.strip().splitlines() if not PROGRESS.match(line)]
    err = "\n".join(lines)
    assert code == 1, err
    assert len(lines) == 1 and match in err, err
    return err


@pytest.mark.parametrize(
    "case",
    [
        ("param", "a.ply", "-o", "out.ply", "--report", "a.ply", "--force"),
        ("param", "a.ply", "-o", "a.ply", "--force"),
        ("param", "a.ply", "-o", "sub/../a.ply", "--force"),
        ("param", "a.ply", "-o", "link.ply", "--force"),
        ("remesh", "a.ply", "--sphere", "s.ply", "--level", "1", "-o", "s.ply", "--force"),
        ("gim", "a.ply", "--sphere", "s.ply", "--size", "9", "-o", "x.exr", "--report", "s.ply", "--force"),
        ("render", "a.ply", "--sphere", "s.ply", "--kind", "area", "-o", "link.png", "--force"),
        ("repair", "a.ply", "-o", "link.ply", "--force"),
        ("report", "a.ply", "-o", ".", "--force"),
        ("run", "g.toml", "--report", "g.toml", "--force"),
    ],
)
def test_an_output_that_is_an_input_is_refused_whatever_force_says(work, capsys, monkeypatch, case):
    monkeypatch.chdir(work)
    os.makedirs("sub")
    os.symlink("a.ply", "link.ply")
    os.symlink("a.ply", "link.png")
    before = _snapshot(work)
    _fails(case, capsys, "input")
    assert _snapshot(work) == before


def test_outputs_that_collide_or_cannot_be_written(work, capsys, monkeypatch):
    monkeypatch.chdir(work)
    (work / "file").write_text("x")
    (work / "dir.ply").mkdir()
    before = _snapshot(work)
    _fails(["param", "a.ply", "-o", "o.ply", "--report", "o.ply"], capsys, "the same file as")
    _fails(["param", "a.ply", "-o", "dir.ply"], capsys, "is a folder")
    _fails(["param", "a.ply", "-o", "file/o.ply"], capsys, "is a file, not a folder")
    assert _snapshot(work) == before


def test_a_graph_file_cannot_grant_itself_force(work, capsys, monkeypatch):
    monkeypatch.chdir(work)
    (work / "out.ply").write_text("keep me")
    text = (work / "g.toml").read_text().replace('params = { path = "out.ply" }', 'params = { path = "out.ply", force = true }')
    (work / "f.toml").write_text(text)
    _fails(["run", "f.toml"], capsys, "cannot allow itself to replace files")
    assert (work / "out.ply").read_text() == "keep me"
    _fails(["run", "g.toml"], capsys, "output exists")  # without --force the file stays
    assert (work / "out.ply").read_text() == "keep me"
    assert main(["run", "g.toml", "--force", "-q"]) == 0  # the command line may allow it
    assert (work / "out.ply").read_bytes().startswith(b"ply")


def test_sigterm_removes_the_temporary_report_folder(work):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen(
        [sys.executable, "-m", "toolkit.app.cli", "report", "a.ply", "-o", "rep", "--level", "3"],
        cwd=work,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    deadline = time.time() + 120
    while time.time() < deadline and not any(p.name.startswith(".rep.tmp.") for p in work.iterdir()):
        time.sleep(0.02)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert "terminated" in err.decode()
    assert sorted(p.name for p in work.iterdir()) == ["a.ply", "g.toml", "s.ply"]


def test_meshlab_nodes_that_write_files_are_refused(work, capsys, monkeypatch):
    monkeypatch.chdir(work)
    (work / "n.toml").write_text(
        'schema = 1\n[[node]]\nid = "scan"\ntype = "read"\nparams = { path = "a.ply" }\n'
        '[[node]]\nid = "nxs"\ntype = "meshlab.nxs_build"\ninputs = ["scan"]\n'
        'params = { output_file = "a.ply" }\n'
    )
    before = _snapshot(work)
    _fails(["run", "n.toml", "--force"], capsys, "writes files itself (its parameter output_file)")
    assert _snapshot(work) == before


def test_a_bound_no_size_meets_fails_naming_the_best_error(work, capsys, monkeypatch):
    monkeypatch.chdir(work)
    before = _snapshot(work)
    err = _fails(
        ["gim", "a.ply", "--sphere", "s.ply", "--error", "1e-7", "--max-size", "17", "-o", "x.exr"],
        capsys,
        "no size up to max_size = 17 meets the bound",
    )
    assert "best error reached" in err and "17x17" in err
    assert _snapshot(work) == before


def test_adaptive_remesh_stops_at_its_face_budget(work, capsys, monkeypatch):
    monkeypatch.chdir(work)
    before = _snapshot(work)
    err = _fails(
        ["remesh", "a.ply", "--error", "1e-9", "--max-faces", "2000", "-o", "r.ply"],
        capsys,
        "needs more than max_faces = 2000 faces; best error reached",
    )
    faces = int(err.split(" faces; raise")[0].rsplit(" ", 1)[1])
    assert 320 <= faces <= 2000
    assert _snapshot(work) == before


def test_a_failed_run_leaves_no_empty_folder(work, capsys, monkeypatch):
    monkeypatch.chdir(work)
    (work / "bad.ply").write_bytes(b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n1\n2\n")
    before = _snapshot(work)
    assert main(["param", "bad.ply", "-o", "new/deeper/s.ply"]) == 1
    assert main(["report", "bad.ply", "-o", "new2/deeper/rep"]) == 1
    capsys.readouterr()
    assert _snapshot(work) == before  # neither new/ nor new2/ was left behind
    assert main(["param", "a.ply", "-o", "made/s.ply"]) == 0  # a successful run makes the folders it needs
    assert (work / "made" / "s.ply").exists()


def test_a_full_disk_and_a_non_utf8_graph_are_user_errors(work, capsys, monkeypatch):
    import errno

    import toolkit.io as tio

    monkeypatch.chdir(work)
    (work / "latin1.toml").write_bytes(b"schema = 1\n# caf\xe9\n")
    _fails(["run", "latin1.toml"], capsys, "not UTF-8 text (byte 0xe9")

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(tio, "write_ply", full)
    before = _snapshot(work)
    _fails(["param", "a.ply", "-o", "new/s.ply"], capsys, "cannot write: No space left on device; nothing written")
    assert _snapshot(work) == before

"""Hostile and malformed input files: every one is a one-line error, exit 1, nothing written.

Each bad file is built in ``tmp_path`` and run through ``toolkit.app.cli.main`` (``check`` and
``param``); the input must be byte-identical afterwards. Also: good files read by our own pass
equal what MeshLab reads, and the isolated native-reader child obeys its time limit and dies
with its parent.
"""

import os
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_entries

from toolkit import shapes
from toolkit.app.cli import main
from toolkit.errors import MeshIOError
from toolkit.io import read_mesh, write_mesh
from toolkit.native import ChildError, run_isolated

try:
    import pymeshlab  # noqa: F401

    HAVE_PYMESHLAB = True
except Exception:
    HAVE_PYMESHLAB = False
needs_pymeshlab = pytest.mark.skipif(not HAVE_PYMESHLAB, reason="pymeshlab not installed")

TETRA_V = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
TETRA_F = "f 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n"
PLY_HEAD = (
    "ply\nformat ascii 1.0\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\n"
    "element face {m}\nproperty list uchar int vertex_indices\nend_header\n"
)


def _binary_ply_cut(path: Path) -> bytes:
    write_mesh(shapes.icosphere(1), path)
    whole = path.read_bytes()
    path.unlink()
    return whole[: len(whole) - 100]


BAD = {
    # name: (file name, bytes or builder, phrases the one-line message must contain)
    "stl_hostile_count": (
        "x.stl",
        b"\0" * 80 + struct.pack("<I", 2**31) + b"\0" * 100,
        ["binary STL header declares 2147483648 triangles", "the file has 184"],
    ),
    "stl_binary_truncated_solid_header": (
        "t.stl",
        b"solid exported" + b"\0" * 66 + struct.pack("<I", 10) + b"\0" * 100,
        ["binary STL header declares 10 triangles = 584 bytes", "the file has 184"],
    ),
    "stl_ascii_inf": (
        "a.stl",
        "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex inf 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid s\n",
        ["triangle 0 coordinate = inf", "1 of 1 triangle"],
    ),
    "stl_ascii_four_corners": (
        "q.stl",
        "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
        "vertex 0 1 0\nvertex 1 1 0\nendloop\nendfacet\nendsolid s\n",
        ["facet 0 has 4 vertices, needs 3; 1 of 1 facet is malformed"],
    ),
    "obj_nan_vertex": (
        "nan.obj",
        TETRA_V.replace("v 0 0 1", "v nan nan nan") + TETRA_F,
        ["line 4: vertex 4 coordinate = nan", "1 of 4 vertices"],
    ),
    "obj_unused_inf_vertex": (
        "inf.obj",
        TETRA_V + "v inf 0 0\n" + TETRA_F,
        ["line 5: vertex 5 coordinate = inf", "1 of 5 vertices"],
    ),
    "obj_word_vertex": (
        "w.obj",
        TETRA_V.replace("v 1 0 0", "v 1 zero 0") + TETRA_F,
        ["line 2: vertex coordinate = 'zero'", "must be a number"],
    ),
    "obj_short_vertex": ("s.obj", TETRA_V.replace("v 1 0 0", "v 1 0") + TETRA_F, ["line 2: vertex 2 has 2 coordinates"]),
    "obj_face_far_negative": (
        "neg.obj",
        TETRA_V + "f -1000 1 2\n" + TETRA_F,
        ["line 5: face vertex index = -1000", "1 of 5 faces"],
    ),
    "obj_face_past_end": ("big.obj", TETRA_V + TETRA_F + "f 1 2 9\n", ["face vertex index = 9", "must be in 1..4"]),
    "obj_zero_based": (
        "zero.obj",
        TETRA_V + "f 0 2 1\nf 0 1 3\nf 1 2 3\nf 2 0 3\n",
        ["line 5: face vertex index = 0", "3 of 4 faces", "0-based"],
    ),
    "obj_two_corner_face": ("two.obj", TETRA_V + TETRA_F + "f 1 2\n", ["line 9: face has 2 corners, needs at least 3"]),
    "off_index_past_end": (
        "o.off",
        "OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 9\n3 0 2 3\n",
        ["line 7: face 0 vertex index = 9", "0..3", "1 of 2 faces"],
    ),
    "off_negative_index": (
        "n.off",
        "OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n3 0 -2 3\n",
        ["line 8: face 1 vertex index = -2", "1 of 2 faces"],
    ),
    "off_counts_past_file": (
        "c.off",
        "OFF\n2000000000 2000000000 0\n0 0 0\n",
        ["header declares 2000000000 vertices and 2000000000 faces", "the file has 1"],
    ),
    "off_bad_header": ("h.off", "OFF\nfour two zero\n", ["header counts = 'four two zero'"]),
    "off_nan_vertex": (
        "v.off",
        "OFF\n4 4 0\n0 0 0\n1 0 0\nnan 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 1 2 3\n3 2 0 3\n",
        ["line 5: vertex 2 coordinate = nan", "1 of 4 vertices"],
    ),
    "off_short_face": (
        "f.off",
        "OFF\n4 1 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n4 0 1 2\n",
        ["face 0 declares 4 corners but has 3 indices"],
    ),
    "ply_count_not_a_number": (
        "abc.ply",
        "ply\nformat ascii 1.0\nelement vertex abc\nproperty float x\nend_header\n",
        ["header line 3: element 'vertex' count = 'abc'", "non-negative integer"],
    ),
    "ply_count_past_file": (
        "huge.ply",
        "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\n"
        "property float x\nproperty float y\nproperty float z\nend_header\n" + "\0" * 60,
        ["element 'vertex' declares 4000000000 records", "only 60 remain"],
    ),
    "ply_truncated_binary": ("cut.ply", _binary_ply_cut, ["element 'face' record", "runs past the end of the file"]),
    "ply_nan_vertex": (
        "nan.ply",
        PLY_HEAD.format(n=3, m=1) + "0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n",
        ["vertex 1 coordinate = nan", "1 of 3 vertices"],
    ),
    "ply_index_past_end": (
        "i.ply",
        PLY_HEAD.format(n=3, m=2) + "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 7\n",
        ["face 1 vertex index = 7", "0..2", "1 of 2 faces"],
    ),
    "ply_index_too_big": (
        "o.ply",
        PLY_HEAD.format(n=3, m=1) + "0 0 0\n1 0 0\n0 1 0\n3 0 1 99999999999999999999\n",
        ["element 'face': a value is too large for its PLY type"],
    ),
    "ply_list_past_end": ("l.ply", PLY_HEAD.format(n=3, m=1) + "0 0 0\n1 0 0\n0 1 0\n200 0 1 2\n", ["list length = 200"]),
    "huge_coordinates": (
        "far.obj",
        "v 1e300 0 0\nv 0 1e300 0\nv 0 0 1e300\nv -1e300 -1e300 -1e300\n" + TETRA_F,
        ["bounding-box diagonal = ", "overflow", "Rescale"],
    ),
    "tiny_coordinates": (
        "near.off",
        "OFF\n4 4 0\n0 0 0\n1e-300 0 0\n0 1e-300 0\n0 0 1e-300\n3 0 2 1\n3 0 1 3\n3 1 2 3\n3 2 0 3\n",
        ["bounding-box diagonal = ", "underflow"],
    ),
}


def _build(tmp_path: Path, name: str, content) -> Path:
    folder = tmp_path / "in"
    folder.mkdir()
    path = folder / name
    data = content(path) if callable(content) else content
    path.write_bytes(data.encode() if isinstance(data, str) else data)
    return path


def _assert_rejected(path: Path, phrases, capsys, tmp_path: Path) -> None:
    """``check`` and ``param`` exit 1 with one stderr line holding ``phrases``; nothing is written."""
    before = path.read_bytes()
    out = tmp_path / "out" / "out.ply"
    for argv in (["check", str(path)], ["param", str(path), "-o", str(out)]):
        code = main(argv)
        cap = capsys.readouterr()
        lines = cap.err.strip().splitlines()
        assert code == 1, (argv[0], cap.err)
        assert len(lines) == 1, cap.err
        assert "internal error" not in cap.err and "Traceback" not in cap.err
        for phrase in phrases:
            assert phrase in lines[0], (phrase, lines[0])
        assert not out.exists()
    assert path.read_bytes() == before
    assert os.listdir(path.parent) == [path.name]


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_file_is_a_one_line_error(case, tmp_path, capsys):
    name, content, phrases = BAD[case]
    path = _build(tmp_path, name, content)
    t = time.perf_counter()
    _assert_rejected(path, phrases, capsys, tmp_path)
    assert time.perf_counter() - t < 30  # bounded: nothing hangs


def test_unreadable_file_is_a_one_line_error(tmp_path, capsys, monkeypatch):
    """A permission error is a MeshIOError (simulated: tests may run as root, who reads anything)."""
    import toolkit.io as tio

    path = _build(tmp_path, "locked.obj", TETRA_V + TETRA_F)

    def refuse(file, *args, **kwargs):
        if os.fspath(file) == str(path):
            raise PermissionError(13, "Permission denied", str(file))
        return open(file, *args, **kwargs)

    monkeypatch.setattr(tio, "open", refuse, raising=False)
    _assert_rejected(path, ["locked.obj: cannot read: permission denied"], capsys, tmp_path)


def test_chmod_000_file_is_a_one_line_error(tmp_path, capsys):
    path = _build(tmp_path, "locked.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    path.chmod(0)
    try:
        if os.access(path, os.R_OK):
            pytest.skip("this user reads files whatever their mode (root)")
        assert main(["check", str(path)]) == 1
        err = capsys.readouterr().err.strip()
        assert err == "locked.off: cannot read: permission denied"
    finally:
        path.chmod(0o644)


def test_pipe_is_not_read(tmp_path, capsys):
    fifo = tmp_path / "pipe.obj"
    os.mkfifo(fifo)
    assert main(["check", str(fifo)]) == 1  # would block forever if opened
    assert "not a regular file" in capsys.readouterr().err


@needs_pymeshlab
def test_native_reader_crash_is_a_one_line_error(tmp_path, capsys):
    """Garbage in a format only MeshLab reads segfaults its reader; symsphere survives and says so."""
    path = _build(tmp_path, "junk.vmi", b"\xff" * 64)
    _assert_rejected(path, ["junk.vmi: cannot read: the MeshLab reader crashed (signal SIG"], capsys, tmp_path)


CUBE = (
    "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
    "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n"
)


@needs_pymeshlab
def test_native_reader_must_return_every_face(tmp_path, capsys):
    """MeshLab drops a face with a repeated vertex: a count mismatch is an error, not a smaller mesh."""
    path = _build(tmp_path, "cube.obj", CUBE + "f 1 1 2\n")
    _assert_rejected(path, ["the MeshLab reader returned 12 triangles, the file's faces make 13"], capsys, tmp_path)


@needs_pymeshlab
def test_native_reader_time_limit(tmp_path, capsys, monkeypatch):
    path = _build(tmp_path, "cube.obj", CUBE)  # quads: read by MeshLab
    assert main(["check", str(path)]) == 0
    capsys.readouterr()
    monkeypatch.setenv("SYMSPHERE_READ_TIME_LIMIT", "0.01")
    _assert_rejected(path, ["cube.obj: cannot read: the MeshLab reader did not finish within 0.01 s"], capsys, tmp_path)
    monkeypatch.setenv("SYMSPHERE_READ_TIME_LIMIT", "soon")
    assert main(["check", str(path)]) == 1
    assert "SYMSPHERE_READ_TIME_LIMIT = 'soon': must be a positive number of seconds" in capsys.readouterr().err


def test_isolated_child_is_killed_at_its_limit():
    t = time.perf_counter()
    with pytest.raises(ChildError, match="did not finish within 0.5 s") as info:
        run_isolated("time:sleep", 60, time_limit=0.5)
    assert info.value.kind == "timeout"
    assert time.perf_counter() - t < 10
    with pytest.raises(ChildError, match=r"crashed \(signal SIGABRT") as info:
        run_isolated("os:abort", time_limit=30)
    assert info.value.kind == "crashed"
    with pytest.raises(ChildError, match="ValueError: invalid literal") as info:
        run_isolated("builtins:int", "x", time_limit=30)
    assert info.value.kind == "raised" and info.value.exc_type == "ValueError"
    assert run_isolated("json:loads", "[1, 2]", time_limit=30) == [1, 2]


def _children(pid: int) -> list[int]:
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(entry))
    return out


def _dead(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] in "ZX"
    except OSError:
        return True


def _wait(predicate, seconds: float) -> bool:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.05)
    return predicate()


def _start_parent(time_limit: float) -> tuple[subprocess.Popen, int]:
    """A Python process that waits on an isolated ``time.sleep(120)``; returns it and its reader child's pid."""
    code = f"import sys; from toolkit.native import run_isolated; run_isolated('time:sleep', 120, time_limit={time_limit})"
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")])}
    parent = subprocess.Popen([sys.executable, "-c", code], env=env)
    assert _wait(lambda: _children(parent.pid), 30), "the parent started no child"
    child = _children(parent.pid)[0]
    time.sleep(0.5)  # let the child reach its prctl
    return parent, child


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux-only")
def test_isolated_child_dies_with_its_parent():
    parent, child = _start_parent(time_limit=300)
    try:
        parent.kill()
        parent.wait()
        assert _wait(lambda: _dead(child), 10), "the reader child outlived its parent"
    finally:
        if not _dead(child):
            os.kill(child, signal.SIGKILL)


@pytest.mark.skipif(not hasattr(signal, "alarm") or not sys.platform.startswith("linux"), reason="needs alarm, /proc")
def test_isolated_child_stops_itself_when_its_parent_cannot():
    """A stopped parent cannot kill the child at the limit; the child's own alarm does."""
    parent, child = _start_parent(time_limit=1)
    try:
        parent.send_signal(signal.SIGSTOP)
        assert _wait(lambda: _dead(child), 15), "the reader child ran past its own limit"
    finally:
        parent.kill()
        parent.wait()
        if not _dead(child):
            os.kill(child, signal.SIGKILL)


# ------------------------------------------------------------------ good input stays as it was
GOOD = {
    "crlf_tabs_comments.obj": "# a comment\r\nv 0 0 0\r\nv\t1 0 0 # mid-line comment\r\nv 0 1 0\r\nv 0 0 1\r\n"
    "vt 0 0\r\nvn 0 0 1\r\nf 1/1/1 3/1/1 2/1/1\r\nf 1//1 2//1 4//1\r\nf 2 3 4\r\nf 3 1 4\r\n",
    "relative_and_forward.obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -1 -2\nv 0 0 1\nf -4 -3 -1\nf 2 3 4\nf 3 1 4\n",
    "one_line_header.off": "OFF 4 4 0\n# comment\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 1 2 3\n3 2 0 3\n",
    "quads.obj": CUBE,
    "colors.off": "COFF\n4 4 0\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n0 1 0 0 0 255 255\n0 0 1 9 9 9 255\n"
    "3 0 2 1\n3 0 1 3\n3 1 2 3\n3 2 0 3\n",
}


@needs_pymeshlab
@pytest.mark.parametrize("name", sorted(GOOD))
def test_good_text_files_read_as_meshlab_reads_them(name, tmp_path):
    from toolkit.io.meshlab import _load

    path = _build(tmp_path, name, GOOD[name])
    ours, theirs = read_mesh(path), _load(str(path))
    np.testing.assert_array_equal(ours.vertices, theirs["vertices"])
    np.testing.assert_array_equal(ours.faces, theirs["faces"])
    assert ("color" in ours.vertex_attrs) == ("color" in theirs)


@needs_pymeshlab
@pytest.mark.slow
def test_shared_corpus_reads_exactly_as_meshlab_reads_it():
    """Our own OBJ / OFF / STL reads give MeshLab's arrays bit for bit, on every corpus file it reads."""
    from conftest import SHARED

    from toolkit.io.meshlab import _load

    checked = 0
    for entry in shared_entries():
        path = SHARED / entry["file"]
        if path.suffix.lower() not in (".obj", ".off", ".stl") or not path.exists():
            continue
        try:
            ours = read_mesh(path)
        except MeshIOError:
            continue  # rejected by our pass (the OFF whose records span lines crashes MeshLab)
        theirs = _load(str(path))
        np.testing.assert_array_equal(ours.vertices, theirs["vertices"], err_msg=entry["name"])
        np.testing.assert_array_equal(ours.faces, theirs["faces"], err_msg=entry["name"])
        checked += 1
    if not checked:
        pytest.skip("shared corpus absent")


def test_a_vertex_in_no_face_is_a_clear_error_and_repair_removes_it(tmp_path, capsys):
    import numpy as np

    from toolkit.io import read_mesh, write_mesh
    from toolkit.mesh import Mesh
    from toolkit.shapes import icosphere

    m = icosphere(2)
    path = tmp_path / "stray.ply"
    write_mesh(Mesh(np.vstack([m.vertices, [[0.0, 0.0, 0.0]]]), m.faces), str(path))
    assert main(["param", str(path), "-o", str(tmp_path / "s.ply")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.endswith(
        "1 of 163 vertices belong to no face (first 162); they have no place on the sphere. symsphere repair removes them"
    )
    assert not (tmp_path / "s.ply").exists()
    assert main(["repair", str(path), "-o", str(tmp_path / "r.ply")]) == 0
    assert main(["param", str(tmp_path / "r.ply"), "-o", str(tmp_path / "s.ply")]) == 0
    assert read_mesh(tmp_path / "s.ply").n_vertices == 162

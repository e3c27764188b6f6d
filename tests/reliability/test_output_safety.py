"""Outputs under hostile use: what symsphere may replace, all or nothing, concurrent runs, long names.

Each case asserts the exit code, a one-line message and that nothing was written or changed
(every file's bytes and mtime, and what kind of file it is).
"""

import contextlib
import json
import os
import socket
import stat
import subprocess
import sys
import time
import urllib.parse
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from toolkit.app.cli import main
from toolkit.io import read_mesh, write_mesh
from toolkit.shapes import ellipsoid

REPO = Path(__file__).resolve().parents[2]
GRAPH = (
    'schema = 1\n[[node]]\nid = "scan"\ntype = "read"\nparams = {{ path = "{src}" }}\n'
    '[[node]]\nid = "save"\ntype = "write"\ninputs = ["scan"]\nparams = {{ path = "{dst}" }}\n'
)


@pytest.fixture()
def work(tmp_path, monkeypatch):
    m = ellipsoid((1.0, 0.7, 0.5), 2)
    write_mesh(m.replace(vertex_attrs={}), str(tmp_path / "a.ply"))
    write_mesh(m, str(tmp_path / "s.ply"))  # carries its exact parameterization
    (tmp_path / "g.toml").write_text(GRAPH.format(src="a.ply", dst="out.ply"))
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _snapshot(folder):
    """Every entry under ``folder``: its kind, and for files their bytes and mtime."""
    out = {}
    for p in sorted(Path(folder).rglob("*")):
        st = p.lstat()
        kind = stat.S_IFMT(st.st_mode)
        out[str(p.relative_to(folder))] = (
            kind,
            p.read_bytes() if stat.S_ISREG(st.st_mode) else None,
            st.st_mtime_ns if stat.S_ISREG(st.st_mode) else None,
        )
    return out


def _fails(argv, capsys, match):
    code = main([str(a) for a in argv])
    lines = [ln for ln in capsys.readouterr().err.strip().splitlines() if ": param:" not in ln and ": gim:" not in ln]
    err = "\n".join(lines)
    assert code == 1, err
    assert len(lines) == 1 and match in err, err
    return err


def _env():
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))


# ----------------------------------------------------------------------------- files it should not touch
def _specials(work):
    os.mkfifo(work / "fifo.ply")
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(work / "sock.ply"))
    (work / "dir.ply").mkdir()
    made = {"fifo": sock}
    try:
        os.mknod(work / "dev.ply", stat.S_IFCHR | 0o600, os.makedev(1, 3))
    except (PermissionError, OSError):
        pass
    return made


@pytest.mark.parametrize("flag", ["--report", "-o"])
def test_a_fifo_device_socket_or_folder_at_an_output_is_refused_whatever_force_says(work, capsys, flag):
    held = _specials(work)
    names = [n for n in ("fifo.ply", "sock.ply", "dev.ply", "dir.ply") if os.path.lexists(work / n)]
    try:
        for name in names:
            before = _snapshot(work)
            argv = (
                ["param", "a.ply", "-o", "x.ply", "--report", name, "--force"]
                if flag == "--report"
                else ["param", "a.ply", "-o", name, "--force"]
            )
            _fails(argv, capsys, "symsphere replaces only regular files")
            assert _snapshot(work) == before, name
            assert not (work / "x.ply").exists()
    finally:
        held["fifo"].close()


def test_an_existing_provenance_sidecar_needs_force(work, capsys):
    (work / "out.ply.provenance.json").write_text("mine")
    before = _snapshot(work)
    _fails(["run", "g.toml", "-q"], capsys, "output exists; pass --force")
    assert _snapshot(work) == before
    assert main(["run", "g.toml", "-q", "--force"]) == 0
    assert json.loads((work / "out.ply.provenance.json").read_text())["output"] == str(work / "out.ply")


def test_a_graph_whose_provenance_sidecar_is_the_graph_file_is_refused(work, capsys):
    (work / "self.ply.provenance.json").write_text(GRAPH.format(src="a.ply", dst="self.ply"))
    before = _snapshot(work)
    for force in ([], ["--force"]):
        _fails(["run", "self.ply.provenance.json", "-q", *force], capsys, "is the input")
        assert _snapshot(work) == before


def test_docs_build_replaces_only_the_pages_it_generated(work, capsys):
    from toolkit.docs import MARKER

    docs = work / "docs"
    assert main(["docs", "build", "--folder", str(docs)]) == 0
    capsys.readouterr()
    page = docs / "write.md"
    assert page.read_text().startswith(MARKER + "\n")
    page.write_text(MARKER + "\nedited, still generated\n")
    assert main(["docs", "build", "--folder", str(docs)]) == 0  # a generated page is replaced
    assert page.read_text() != MARKER + "\nedited, still generated\n"
    page.write_text("# my own notes\n")
    (docs / "index.md").write_text(MARKER + "\nold index\n")
    before = _snapshot(work)
    _fails(["docs", "build", "--folder", str(docs)], capsys, "write.md: output exists; pass --force")
    assert _snapshot(work) == before  # not even the generated index was replaced: all or nothing
    assert main(["docs", "build", "--folder", str(docs), "--force"]) == 0
    assert page.read_text().startswith(MARKER)


def test_report_force_never_deletes_an_input_link_or_the_users_files(work, capsys):
    vict = work / "vict"
    vict.mkdir()
    (vict / "notes.txt").write_text("the user's")
    os.symlink(work / "a.ply", vict / "link.ply")
    before = _snapshot(work)
    _fails(["report", vict / "link.ply", "-o", vict, "--force"], capsys, "holds the input")
    assert _snapshot(work) == before
    _fails(["report", "a.ply", "--sphere", "s.ply", "-o", vict, "--force"], capsys, "holds files symsphere did not write")
    assert _snapshot(work) == before
    os.symlink(vict, work / "alias")
    _fails(["report", "a.ply", "--sphere", "s.ply", "-o", "alias", "--force"], capsys, "is a symlink")
    assert _snapshot(work) == {**before, **{k: v for k, v in _snapshot(work).items() if k == "alias"}}


# ----------------------------------------------------------------------------- all or nothing
def _fill(folder):
    fd = os.open(folder / "filler", os.O_WRONLY | os.O_CREAT | os.O_APPEND)
    try:
        while True:
            os.write(fd, b"\0" * 512)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def _tmpfs(mnt, size):
    """A small tmpfs at ``mnt`` (skipped where mounting is not allowed)."""
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mnt)], capture_output=True).returncode:
        mnt.rmdir()
        pytest.skip("cannot mount a small tmpfs here")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", str(mnt)], check=True)
        mnt.rmdir()


@pytest.fixture()
def full_disk(work):
    """A 64 KiB tmpfs filled to the last byte."""
    with _tmpfs(work / "full", "64k") as mnt:
        _fill(mnt)
        yield mnt


def test_a_report_on_a_full_disk_leaves_no_output(work, full_disk, capsys):
    before = _snapshot(work)
    _fails(["param", "a.ply", "-o", "s2.ply", "--report", full_disk / "r.json"], capsys, "No space left on device")
    assert _snapshot(work) == before and not (work / "s2.ply").exists()


def test_docs_build_on_a_full_disk_changes_no_page(work, capsys):
    from toolkit.docs import MARKER

    with _tmpfs(work / "full", "1m") as mnt:
        assert main(["docs", "build", "--folder", str(mnt / "d")]) == 0
        (mnt / "d" / "write.md").write_text(MARKER + "\nold\n")
        _fill(mnt)
        before = _snapshot(mnt)
        _fails(["docs", "build", "--folder", str(mnt / "d")], capsys, "No space left on device")
        assert _snapshot(mnt) == before  # no page is 0 bytes, none half replaced


def test_a_bad_preview_extension_fails_before_the_work(work, capsys):
    before = _snapshot(work)
    t0 = time.perf_counter()
    _fails(
        ["gim", "a.ply", "--sphere", "s.ply", "--size", "9", "-o", "x.exr", "--preview", "g.txt"],
        capsys,
        "--preview g.txt: cannot write format '.txt'",
    )
    _fails(["param", "a.ply", "-o", "x.xyz"], capsys, "-o x.xyz: cannot write format '.xyz'")
    _fails(
        ["remesh", "a.ply", "--sphere", "s.ply", "--level", "1", "--uv-atlas", "-o", "x.off"],
        capsys,
        "--uv-atlas needs a format that stores per-corner UVs",
    )
    assert _snapshot(work) == before
    assert time.perf_counter() - t0 < 60  # refused before any parameterization ran


def test_a_failing_writer_removes_what_the_run_wrote_before(work, capsys, monkeypatch):
    import errno

    import toolkit.io.jsonfile as jf

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(jf.os, "fsync", full)
    before = _snapshot(work)
    _fails(
        ["remesh", "a.ply", "--sphere", "s.ply", "--level", "1", "-o", "r.ply", "--report", "r.json"],
        capsys,
        "No space left on device; nothing written",
    )
    assert _snapshot(work) == before


def test_remesh_uv_atlas_is_written_to_obj_and_ply(work, capsys):
    assert main(["remesh", "a.ply", "--sphere", "s.ply", "--level", "1", "--uv-atlas", "-o", "r.obj"]) == 0
    assert main(["remesh", "a.ply", "--sphere", "s.ply", "--level", "1", "--uv-atlas", "-o", "r.ply"]) == 0
    ply = read_mesh("r.ply")
    uv = ply.face_attrs["wedge_uv"]
    assert uv.shape == (ply.n_faces, 3, 2) and 0 <= uv.min() and uv.max() <= 1
    lines = (work / "r.obj").read_text().splitlines()
    vt = np.array([[float(x) for x in ln.split()[1:3]] for ln in lines if ln.startswith("vt ")])
    faces = [ln.split()[1:] for ln in lines if ln.startswith("f ")]
    corners = np.array([[int(c.split("/")[1]) - 1 for c in f] for f in faces])
    assert len(faces) == ply.n_faces and corners.max() < len(vt)
    np.testing.assert_allclose(vt[corners], uv, atol=1e-6)  # the OBJ's per-corner UVs are the atlas
    assert not any(ln.startswith(("mtllib", "usemtl")) for ln in lines)
    assert sorted(p.name for p in work.iterdir() if p.name.startswith("r.")) == ["r.obj", "r.ply"]


# ----------------------------------------------------------------------------- batch
def _batch_graph(work, name="out.ply"):
    (work / "b.toml").write_text(GRAPH.format(src="x.ply", dst=name))
    return work / "b.toml"


def test_batch_refuses_to_replace_a_file_it_never_wrote(work, capsys):
    graph = _batch_graph(work)
    ins = work / "in"
    ins.mkdir()
    (ins / "a.ply").write_bytes((work / "a.ply").read_bytes())
    (work / "o" / "a").mkdir(parents=True)
    (work / "o" / "a" / "out.ply").write_text("the user's")
    before = _snapshot(work)
    _fails(["batch", graph, ins, "-o", "o", "-q", "--workers", "1"], capsys, "output exists; pass --force")
    assert _snapshot(work) == before
    assert main(["batch", str(graph), str(ins), "-o", "o", "-q", "--workers", "1", "--force"]) == 0
    assert read_mesh(work / "o" / "a" / "out.ply").n_faces == read_mesh(work / "a.ply").n_faces
    capsys.readouterr()
    assert main(["batch", str(graph), str(ins), "-o", "o", "-q", "--workers", "1"]) == 0  # its own: skipped


def test_batch_input_named_like_the_summary_is_refused_up_front(work, capsys):
    graph = _batch_graph(work)
    for sub in ("in", "x", "y"):
        (work / sub).mkdir()
    (work / "in" / "batch_summary.csv.ply").write_bytes((work / "a.ply").read_bytes())
    (work / "x" / "a.ply").write_bytes((work / "a.ply").read_bytes())
    (work / "y" / "a.ply").write_bytes((work / "a.ply").read_bytes())
    before = _snapshot(work)
    _fails(["batch", graph, work / "in", "-o", "o", "-q"], capsys, "the batch summary's name")
    _fails(["batch", graph, work / "x" / "a.ply", work / "y" / "a.ply", "-o", "o", "-q"], capsys, "would both write")
    (work / "o").mkdir()
    (work / "o" / "a").write_text("a file where the input's folder goes")
    _fails(["batch", graph, work / "x" / "a.ply", "-o", "o", "-q"], capsys, "exists and is not a folder")
    (work / "o" / "a").unlink()
    (work / "o").rmdir()
    assert _snapshot(work) == before and not (work / "o").exists()


def half_then_hang(task):
    """A worker that leaves a temporary file in its input's folder, then hangs (for the timeout test)."""
    os.makedirs(task.folder, exist_ok=True)
    Path(task.folder, ".out.abcdefgh.tmp.ply").write_bytes(b"half")
    time.sleep(3600)


def test_a_timed_out_input_leaves_no_folder(work):
    from toolkit.app.batch import run_batch

    graph = _batch_graph(work)
    ins = work / "in"
    ins.mkdir()
    (ins / "a.ply").write_bytes((work / "a.ply").read_bytes())
    s = run_batch(str(graph), [str(ins)], str(work / "o"), workers=1, timeout=3, _task_fn=half_then_hang)
    assert [r["status"] for r in s.records] == ["failed"]
    assert sorted(p.name for p in (work / "o").iterdir()) == ["batch_summary.csv", "batch_summary.json"]


def test_a_killed_batch_parent_leaves_nothing_that_the_summary_and_a_rerun_disagree_on(work):
    from toolkit.app.batch import SIDECAR, run_batch

    graph = _batch_graph(work)
    ins = work / "in"
    ins.mkdir()
    for k in range(5):
        write_mesh(ellipsoid((1.0, 0.8 - 0.05 * k, 0.5), 4).replace(vertex_attrs={}), ins / f"e{k}.ply")
    out = work / "o"
    proc = subprocess.Popen(
        [sys.executable, "-m", "toolkit.app.cli", "batch", str(graph), str(ins), "-o", str(out), "--workers", "1", "-q"],
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    deadline = time.monotonic() + 120
    while not list(out.glob(f"*/{SIDECAR}")) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    proc.terminate()  # the parent only: its pool worker is never told
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    summary = {r["name"]: r for r in json.loads((out / "batch_summary.json").read_text())["inputs"]}
    failed = {n for n, r in summary.items() if r["status"] == "failed"}
    assert failed, "the batch finished before it was stopped"
    for name in failed:  # a rerun redoes what the summary calls failed, and nothing of it is left
        assert not (out / name).exists(), sorted(p.name for p in (out / name).iterdir())
    time.sleep(1.0)  # a worker that outlived its parent would write now
    assert {p.parent.name for p in out.glob(f"*/{SIDECAR}")} == set(summary) - failed
    resumed = run_batch(str(graph), [str(ins)], str(out), workers=1)
    assert {r["name"] for r in resumed.records if r["status"] == "skipped"} == set(summary) - failed
    assert {r["name"] for r in resumed.records if r["status"] == "done"} == failed


# ----------------------------------------------------------------------------- concurrency and paths
def _wait_for_lock(folder, proc, timeout=120):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        if any(p.name.endswith(".symsphere-lock") for p in Path(folder).iterdir()):
            return
        time.sleep(0.01)
    raise AssertionError(f"the first run took no lock: {proc.communicate()}")


REPORT = ["report", "a.ply", "--sphere", "s.ply", "--level", "1", "--width", "64", "--height", "48", "-q"]


def test_two_reports_to_one_folder_the_first_wins(work):
    cli = [sys.executable, "-m", "toolkit.app.cli"]
    first = subprocess.Popen(cli + REPORT + ["-o", "same"], cwd=work, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    _wait_for_lock(work, first)
    time.sleep(0.3)
    second = subprocess.run(cli + REPORT + ["-o", "same"], cwd=work, env=_env(), capture_output=True, text=True)
    out, err = first.communicate(timeout=300)
    assert first.returncode == 0, err
    lines = second.stderr.strip().splitlines()
    assert second.returncode == 1 and len(lines) == 1 and "another symsphere run" in lines[0], second.stderr
    assert (work / "same" / "report.html").exists()
    # With --force the second waits for the first and then replaces its folder whole; nothing interleaves.
    first = subprocess.Popen(
        cli + REPORT + ["-o", "same", "--force"], cwd=work, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    _wait_for_lock(work, first)
    second = subprocess.run(cli + REPORT + ["-o", "same", "--force"], cwd=work, env=_env(), capture_output=True, text=True)
    first.communicate(timeout=300)
    assert first.returncode == 0 and second.returncode == 0, second.stderr
    assert not [p for p in work.iterdir() if p.name.startswith(".")]  # no temporary folder, no lock left
    names = set(os.listdir(work / "same"))
    assert json.loads((work / "same" / ".symsphere-files.json").read_text())["files"] == sorted(names - {".symsphere-files.json"})


def test_an_output_another_run_holds_is_refused_or_with_force_waited_for(work, capsys):
    from toolkit.io.locks import OutputLock

    held = OutputLock(str(work / "p.ply"))
    held.acquire(wait=False)  # as a first run that is still working would
    try:
        before = _snapshot(work)
        err = _fails(["param", "a.ply", "-o", "p.ply", "--report", "r.json", "-q"], capsys, "another symsphere run")
        assert f"(pid {os.getpid()})" in err
        assert _snapshot(work) == before
        waiter = subprocess.Popen(
            [sys.executable, "-m", "toolkit.app.cli", "param", "a.ply", "-o", "p.ply", "-q", "--force"],
            cwd=work,
            env=_env(),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        time.sleep(3)
        assert waiter.poll() is None and not (work / "p.ply").exists()  # waiting, nothing written
        (work / "p.ply").write_bytes((work / "s.ply").read_bytes())  # what the first run wrote
    finally:
        held.release()
    _, err = waiter.communicate(timeout=300)
    assert waiter.returncode == 0, err
    assert read_mesh(work / "p.ply").n_vertices == read_mesh(work / "a.ply").n_vertices
    assert not [p for p in work.iterdir() if p.name.startswith(".")]


def _small_report(out):
    """The cheapest report of the ellipsoid with its own sphere, into folder ``out``."""
    return ["report", "a.ply", "--sphere", "s.ply", "--level", "0", "--no-geometry-image"] + [
        "--width", "32", "--height", "32", "-q", "-o", out,
    ]  # fmt: skip


def test_a_long_legal_output_name_works_and_a_too_long_sidecar_is_refused_up_front(work, capsys):
    long = "n" * 242 + ".ply"
    assert len(long) == 246
    assert main(["param", "a.ply", "-o", long, "--report", "r" * 241 + ".json", "-q"]) == 0
    assert read_mesh(long).n_vertices == read_mesh("a.ply").n_vertices
    assert main(_small_report("d" * 250)) == 0
    capsys.readouterr()
    (work / "long.toml").write_text(GRAPH.format(src="a.ply", dst=long.replace("n", "m")))
    before = _snapshot(work)
    _fails(["run", "long.toml", "-q"], capsys, "file name too long (262 bytes")  # its provenance sidecar
    assert _snapshot(work) == before


# ----------------------------------------------------------------------------- report links
class _Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.urls = []

    def handle_starttag(self, tag, attrs):
        self.urls += [v for k, v in attrs if k in ("href", "src")]


def test_report_links_are_url_encoded(work):
    from toolkit.app.report import make_report

    name = "a#b%20c?"
    (work / f"{name}.ply").write_bytes((work / "a.ply").read_bytes())
    out = work / "rep"
    make_report(
        str(work / f"{name}.ply"),
        str(out),
        sphere_path=str(work / "s.ply"),
        width=32,
        height=32,
        remesh_level=0,
        geometry_image=False,
    )
    p = _Links()
    p.feed((out / "report.html").read_text(encoding="utf-8"))
    hrefs = [u for u in p.urls if u.endswith(".ply")]
    assert hrefs and all("#" not in u and "?" not in u for u in p.urls)
    for url in p.urls:
        parsed = urllib.parse.urlsplit(url)
        assert not parsed.query and not parsed.fragment
        assert (out / urllib.parse.unquote(parsed.path)).is_file(), url
    assert any(urllib.parse.unquote(u).startswith(name) for u in hrefs)


def test_a_graph_that_fails_after_a_write_leaves_nothing(work, capsys):
    from toolkit.shapes import torus

    write_mesh(torus(), str(work / "t.ply"))
    (work / "two.toml").write_text(
        'schema = 1\n[[node]]\nid = "scan"\ntype = "read"\nparams = { path = "t.ply" }\n'
        '[[node]]\nid = "raw"\ntype = "write"\ninputs = ["scan"]\nparams = { path = "raw.ply" }\n'
        '[[node]]\nid = "check"\ntype = "mesh_check"\ninputs = ["raw"]\n'
        '[[node]]\nid = "save"\ntype = "write"\ninputs = ["check"]\nparams = { path = "checked.ply" }\n'
    )
    before = _snapshot(work)
    _fails(["run", "two.toml", "-q", "--report", "r.json"], capsys, "genus 1")
    assert _snapshot(work) == before  # raw.ply was written first, and is gone with the rest


def test_a_second_batch_into_one_folder_is_refused(work, capsys):
    from toolkit.io.locks import OutputLock

    graph = _batch_graph(work)
    (work / "o").mkdir()
    held = OutputLock(str(work / "o" / "batch_summary"))
    held.acquire(wait=False)  # a batch that is still running
    try:
        before = _snapshot(work)
        _fails(["batch", graph, work / "a.ply", "-o", "o", "-q", "--force"], capsys, "another symsphere run")
        assert _snapshot(work) == before
    finally:
        held.release()


def test_a_report_folder_with_a_file_added_by_the_user_is_not_replaced(work, capsys):
    args = _small_report("rep")
    assert main(args) == 0
    assert main(args + ["--force"]) == 0  # all of it symsphere's: replaced
    (work / "rep" / "mine.txt").write_text("the user's")
    capsys.readouterr()
    before = _snapshot(work)
    _fails(args + ["--force"], capsys, "holds files symsphere did not write ('mine.txt' first)")
    assert _snapshot(work) == before


def test_a_graph_writing_an_unknown_format_is_refused_before_it_runs(work, capsys):
    (work / "xyz.toml").write_text(GRAPH.format(src="a.ply", dst="out.xyz"))
    before = _snapshot(work)
    _fails(["run", "xyz.toml", "-q"], capsys, 'path = "out.xyz": must end in .ply, .obj')
    assert _snapshot(work) == before


def test_ctrl_c_after_the_first_output_leaves_nothing(work, capsys, monkeypatch):
    import toolkit.io.jsonfile as jf

    def interrupted(*args, **kwargs):
        assert [p.name for p in work.iterdir() if p.name.startswith(".x.")], "-o is staged by now"
        raise KeyboardInterrupt

    monkeypatch.setattr(jf.json, "dump", interrupted)
    before = _snapshot(work)
    assert main(["param", "a.ply", "-o", "x.ply", "--report", "new/r.json", "-q"]) == 130
    assert capsys.readouterr().err.strip() == "interrupted"
    assert _snapshot(work) == before  # no x.ply, no temporary file, no lock, no folder new/

"""More hostile probes of the guarantees: cache folders, cache entries that are not files, interrupts
during a native import, warnings on one line."""

import os
import sys

import numpy as np
import pytest

from tests.reliability.clirun import refused, snapshot, symsphere
from toolkit import shapes
from toolkit.app.cli import main
from toolkit.io import write_mesh

READ = 'schema = 1\n[[node]]\nid = "scan"\ntype = "read"\nparams = { path = "a.ply" }\n'
GRAPH = READ + (
    '[[node]]\nid = "split"\ntype = "symmetry_split"\ninputs = ["scan"]\n'
    '[[node]]\nid = "save"\ntype = "write"\ninputs = ["split"]\nparams = { path = "out.ply" }\n'
)
KEY = "ab" + "0" * 62


@pytest.fixture()
def work(tmp_path, monkeypatch):
    m = shapes.ellipsoid((1.0, 0.7, 0.5), 2)
    write_mesh(m.replace(vertex_attrs={}), str(tmp_path / "a.ply"))
    write_mesh(m, str(tmp_path / "s.ply"))  # carries its exact parameterization
    (tmp_path / "g.toml").write_text(GRAPH)
    (tmp_path / "note.txt").write_text("the user's file")
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.mark.parametrize(
    "args, phrase",
    [
        (["report", "a.ply", "--sphere", "s.ply", "-o", "r", "--cache", "r", "--no-geometry-image"], "--cache r: is the output"),
        (
            ["report", "a.ply", "--sphere", "s.ply", "-o", "r", "--cache", "r/c", "--no-geometry-image"],
            "--cache r/c: is the output",
        ),
        (
            ["report", "a.ply", "--sphere", "s.ply", "-o", "r", "--cache", "note.txt", "--no-geometry-image"],
            "note.txt: is a file, not a folder",
        ),
        (["run", "g.toml", "--cache", "g.toml"], "g.toml: is a file, not a folder"),
        (["run", "g.toml", "--cache", "out.ply"], "--cache out.ply: is the output"),
        (["run", "g.toml", "--cache", "r.json", "--report", "r.json"], "--cache r.json: is the output"),
    ],
)
def test_a_cache_folder_that_is_a_file_or_lies_in_an_output_is_refused_before_the_work(work, capsys, args, phrase):
    before = snapshot(work)
    assert main(args + ["-q"]) == 1
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and phrase in lines[0], lines
    assert snapshot(work) == before


def test_a_cache_folder_that_is_a_pipe_is_refused_in_python_too(work):
    import symsphere
    from toolkit.cache import Cache
    from toolkit.errors import MeshIOError

    os.mkfifo(work / "pipe")
    with pytest.raises(MeshIOError, match="pipe: is a FIFO"):
        Cache(str(work / "pipe"))
    with pytest.raises(MeshIOError, match="is the output"):
        symsphere.run(str(work / "g.toml"), cache=str(work / "out.ply"))
    assert not (work / "out.ply").exists()


def _entry(folder):
    from toolkit.cache import Cache

    Cache(str(folder)).put(KEY, ({"mesh": shapes.icosphere(1)}, {"n": 1}))
    path = folder / KEY[:2] / KEY
    assert (path / "arrays.npz").is_file()  # the premise: a good entry on disk
    return path


@pytest.mark.parametrize("swap", ["fifo", "device", "folder"])
def test_cache_entry_files_that_are_not_regular_files_are_never_opened(tmp_path, swap):
    from toolkit.cache import Cache, CacheWarning

    path = _entry(tmp_path / "cache")
    target = path / "arrays.npz"
    target.unlink()
    if swap == "fifo":
        os.mkfifo(target)  # opening it would block until something writes
    elif swap == "device":
        target.symlink_to("/dev/zero")  # reading it would never end
    else:
        target.mkdir()
    with pytest.warns(CacheWarning, match="arrays.npz is not a regular file"):
        assert Cache(str(tmp_path / "cache")).get(KEY) is None


def test_a_cache_entry_file_past_the_memory_budget_is_not_read(tmp_path, monkeypatch):
    from toolkit.cache import Cache, CacheWarning

    path = _entry(tmp_path / "cache")
    size = (path / "arrays.npz").stat().st_size
    monkeypatch.setenv("SYMSPHERE_MEMORY_BUDGET", str(size - 1))
    with pytest.warns(CacheWarning, match="arrays.npz holds .* bytes, over the memory budget"):
        assert Cache(str(tmp_path / "cache")).get(KEY) is None
    monkeypatch.setenv("SYMSPHERE_MEMORY_BUDGET", str(10 * size))
    out, rep = Cache(str(tmp_path / "cache")).get(KEY)
    np.testing.assert_array_equal(out["mesh"].faces, shapes.icosphere(1).faces)


def test_a_warning_is_one_line_on_the_command_line(work):
    # a bad cache entry is a warning, and the run still succeeds: one line, no source line of ours
    code, _ = symsphere(["run", "g.toml", "--cache", "c", "-q"], work)
    assert code == 0
    (entry,) = [os.path.join(root, "arrays.npz") for root, _d, names in os.walk(work / "c") if "arrays.npz" in names]
    os.unlink(entry)
    os.mkfifo(entry)
    os.unlink(work / "out.ply")
    os.unlink(work / "out.ply.provenance.json")
    code, lines = symsphere(["run", "g.toml", "--cache", "c", "-q"], work, timeout=120)
    assert code == 0, lines
    assert len(lines) == 1 and lines[0].startswith("warning: CacheWarning: cache entry"), lines
    assert "not a regular file" in lines[0]


def _interrupting_finder(name):
    """A meta-path finder that fails ``import name`` as a native module does when a signal cuts
    its initialisation short: an ImportError raised while handling the interrupt."""

    class Finder:
        @staticmethod
        def find_spec(fullname, path=None, target=None):
            if fullname != name:
                return None
            try:
                raise KeyboardInterrupt
            except KeyboardInterrupt:
                raise ImportError("initialization failed")  # noqa: B904 - as the native module does

    return Finder


@pytest.mark.parametrize(
    "module, load",
    [
        ("open3d", lambda: __import__("toolkit.open3d_support", fromlist=["o3d"]).o3d()),
        ("pymeshlab", lambda: __import__("toolkit.io.meshlab", fromlist=["_pymeshlab"])._pymeshlab()),
        (
            "xatlas",
            lambda: __import__("remesh.output", fromlist=["wedge_uv_atlas"]).wedge_uv_atlas(
                shapes.icosphere(0).vertices, shapes.icosphere(0).faces
            ),
        ),
    ],
)
def test_an_interrupt_during_a_native_import_is_an_interrupt_not_a_missing_dependency(monkeypatch, module, load):
    from toolkit.open3d_support import o3d

    o3d.cache_clear()
    monkeypatch.delitem(sys.modules, module, raising=False)
    monkeypatch.setattr(sys, "meta_path", [_interrupting_finder(module), *sys.meta_path])
    try:
        with pytest.raises(KeyboardInterrupt):
            load()
    finally:
        o3d.cache_clear()


def test_the_interrupt_is_found_anywhere_in_the_chain_and_plain_errors_pass():
    from toolkit.errors import raise_interrupt

    class Terminated(BaseException):
        pass

    def chained():
        try:
            try:
                raise Terminated
            except Terminated as first:
                raise OSError("a shared library") from first
        except OSError:
            try:
                raise ImportError("initialization failed")  # noqa: B904
            except ImportError as outer:
                return outer

    with pytest.raises(Terminated):
        raise_interrupt(chained())
    raise_interrupt(ImportError("a plain missing module"))  # nothing behind it: returns


def test_refused_helper_still_counts_one_line(work):
    # the one-line helper sees the same cache refusal from a child process
    refused(["run", "g.toml", "--cache", "note.txt"], work, ["--cache note.txt: is a file, not a folder"])


def test_python_writers_are_all_or_nothing_like_the_commands(work):
    import symsphere
    from toolkit.errors import MeshIOError

    image = symsphere.geometry_image(str(work / "s.ply"), size=9)
    before = snapshot(work)
    with pytest.raises(MeshIOError, match="p.ply: cannot write format '.ply' here"):
        image.save(str(work / "g.exr"), preview=str(work / "p.ply"))  # the EXR is not left behind
    with pytest.raises(MeshIOError, match="out.ply.provenance.json: is the input"):
        symsphere.run(str(work / "g.toml"), report=str(work / "out.ply.provenance.json"))
    assert snapshot(work) == before
    assert image.save(str(work / "g.exr"), preview=str(work / "p.png")) == str(work / "g.exr")
    assert (work / "p.png").stat().st_size > 0


def test_python_arrays_that_would_be_silently_cast_or_allocate_past_the_budget_are_refused():
    import symsphere
    from toolkit.errors import MeshValidationError, ResourceLimitError

    m = shapes.ellipsoid((1.0, 0.7, 0.5), 1)
    with pytest.raises(MeshValidationError, match="vertices must be real numbers"):
        symsphere.check((m.vertices + 1e-3j, m.faces))
    huge = np.broadcast_to(np.float32(0.0), (65537, 65537, 3))  # declares 48 GiB, holds 4 bytes
    with pytest.raises(ResourceLimitError, match="image: image 65537x65537 with 3 channels needs"):
        symsphere.mesh_from_image(huge)


@pytest.mark.parametrize(
    "args",
    [
        ["param", "a.ply", "-o", "b.ply", "--report", ".b.ply.symsphere-lock", "--force"],
        ["report", "a.ply", "--sphere", "s.ply", "-o", "r.symsphere-lock", "--no-geometry-image"],
    ],
)
def test_an_output_named_like_a_lock_is_refused_since_releasing_the_lock_would_delete_it(work, capsys, args):
    before = snapshot(work)
    assert main(args + ["-q"]) == 1
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and "names ending in .symsphere-lock are symsphere's output locks" in lines[0], lines
    assert snapshot(work) == before

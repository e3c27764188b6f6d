"""User mistakes and hostile environments end as one line and exit 1, never exit 3, a crash or a hang.

Each case runs the command line in a child process and asserts the exit code, a single line on
stderr (progress lines aside), nothing written and the inputs unchanged; what should work (file
names that are not UTF-8, a huge read time limit) must work.
"""

import os
import shutil
import sys

import pytest
from clirun import GB, REPO, refused, snapshot, symsphere

from toolkit.io import read_mesh, write_mesh
from toolkit.shapes import icosphere

GRAPH = REPO / "tests" / "graphs" / "batch_parameterize.toml"


def _has(module):
    try:
        __import__(module)
        return True
    except Exception:
        return False


# ------------------------------------------------------------------ picture sizes
@pytest.mark.skipif(not _has("polyscope"), reason="polyscope not installed")
@pytest.mark.parametrize(
    "extra, phrase",
    [
        (["--width", 16385], "view: image 16385x640: the renderer draws at most 16384 pixels a side"),
        (["--backend", "pictures", "--width", 20000, "--height", 20000], "(drawn at 40000x40000)"),
    ],
)
def test_view_sizes_past_the_renderer_are_refused_up_front(work, extra, phrase):
    refused(["view", "a.ply", "--sphere", "s.ply", "--screenshot", "v.png", *extra], work, [phrase])


def test_a_render_past_the_memory_budget_is_refused_before_drawing(work):
    refused(
        ["render", "a.ply", "--sphere", "s.ply", "--kind", "area", "--width", 8192, "--height", 8192, "-o", "r.png"],
        work,
        ["render: image 8192x8192 (drawn at 16384x16384) needs an estimated", "address-space limit"],
        limit=6 * GB,
    )


def test_render_sizes_are_checked_in_the_library_too(monkeypatch):
    from toolkit.errors import PreconditionError, ResourceLimitError
    from toolkit.pictures.renderer import check_frame

    with pytest.raises(PreconditionError, match="at most 16384 pixels a side"):
        check_frame(8193, 16, supersample=2)
    monkeypatch.setenv("SYMSPHERE_MEMORY_BUDGET", "10M")
    with pytest.raises(ResourceLimitError, match="image 1000x1000 \\(drawn at 2000x2000\\) needs an estimated"):
        check_frame(1000, 1000, supersample=2, backend="software")
    check_frame(100, 100, supersample=2, backend="software")  # 40000 pixels fit


# ------------------------------------------------------------------ file names and files
NAME = b"sp\xffot"  # not UTF-8


@pytest.mark.parametrize("command", ["gim", "report", "batch", "remesh", "compare", "native"])
def test_file_names_that_are_not_utf8_work(work, command):
    folder = os.fsencode(work)
    shutil.copy(REPO / "examples" / "spot.obj", os.path.join(folder, NAME + b".obj"))
    write_mesh(icosphere(1), os.fsdecode(os.path.join(folder, NAME + b".3ds")))  # read by MeshLab
    inp = NAME + b".obj"
    args = {
        "gim": ["gim", inp, "--size", 9, "-o", NAME + b".exr", "-q"],
        "report": ["report", inp, "-o", NAME + b"_report"],
        "batch": ["batch", GRAPH, inp, "-o", b"out", "-q"],
        "remesh": ["remesh", inp, "--level", 1, "-o", NAME + b"_r.obj"],  # written by MeshLab
        "compare": ["compare", inp, "--methods", "symmetry", "-o", NAME + b"_c"],
        "native": ["check", NAME + b".3ds"],
    }[command]
    code, lines = symsphere(args, work)
    assert code == 0, lines
    if command == "remesh":
        assert read_mesh(os.fsdecode(os.path.join(folder, NAME + b"_r.obj"))).n_faces == 80
    elif command == "compare":
        assert os.path.getsize(os.path.join(folder, NAME + b"_c", b"compare.html")) > 0
    elif command == "gim":
        code, lines = symsphere(["gim-mesh", NAME + b".exr", "-o", NAME + b".ply"], work)
        assert code == 0, lines
        assert read_mesh(os.fsdecode(os.path.join(folder, NAME + b".ply"))).n_faces == 2 * 8 * 8
    elif command == "report":
        assert os.path.getsize(os.path.join(folder, NAME + b"_report", b"report.html")) > 0
    elif command == "batch":
        assert os.path.exists(os.path.join(folder, b"out", NAME, b"sphere.ply"))
        assert NAME in open(os.path.join(folder, b"out", b"batch_summary.csv"), "rb").read()


def test_a_huge_read_time_limit_is_taken_as_no_limit(work):
    write_mesh(icosphere(1), str(work / "ico.3ds"))  # read by the isolated native reader
    code, lines = symsphere(["check", "ico.3ds"], work, env={"SYMSPHERE_READ_TIME_LIMIT": "99999999999"})
    assert code == 0, lines
    refused(
        ["check", "ico.3ds"],
        work,
        ["SYMSPHERE_READ_TIME_LIMIT = 'inf': must be a positive number"],
        env={"SYMSPHERE_READ_TIME_LIMIT": "inf"},
    )


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no named pipes")
@pytest.mark.parametrize("case", ["glob", "item", "graph", "exr", "sphere"])
def test_pipes_are_never_opened_as_inputs(work, case):
    """A pipe matched by a glob or named directly is refused at once (opening it would block)."""
    shutil.copy(work / "a.ply", work / "b.ply")
    name = {"glob": "p.ply", "item": "p.ply", "graph": "p.toml", "exr": "p.exr", "sphere": "p.ply"}[case]
    os.mkfifo(work / name)
    args = {
        "glob": ["batch", GRAPH, "*.ply", "-o", "out"],
        "item": ["batch", GRAPH, "p.ply", "-o", "out"],
        "graph": ["run", "p.toml"],
        "exr": ["gim-mesh", "p.exr", "-o", "m.ply"],
        "sphere": ["gim", "a.ply", "--sphere", "p.ply", "--size", 9, "-o", "g.exr"],
    }[case]
    refused(args, work, [f"{name}: not a regular file (a pipe, socket or device)"], timeout=120)


# ------------------------------------------------------------------ libraries' messages
@pytest.mark.skipif(not _has("pymeshlab"), reason="pymeshlab not installed")
def test_a_failing_meshlab_node_is_one_line(work):
    (work / "ml.toml").write_text(
        'schema = 1\n[[node]]\nid = "scan"\ntype = "read"\nparams = { path = "a.ply" }\n'
        '[[node]]\nid = "sel"\ntype = "meshlab.compute_selection_by_condition_per_vertex"\ninputs = ["scan"]\n'
        'params = { condselect = "(q < " }\n'
        '[[node]]\nid = "save"\ntype = "write"\ninputs = ["sel"]\nparams = { path = "out.ply" }\n'
    )
    refused(
        ["run", "ml.toml"], work, ["meshlab.compute_selection_by_condition_per_vertex: Failed to apply filter", "; Details: "]
    )


@pytest.mark.skipif(not _has("polyscope") or not sys.platform.startswith("linux"), reason="polyscope on Linux")
def test_view_on_a_dead_display_is_one_line(work):
    refused(
        ["view", "a.ply", "--sphere", "s.ply"],
        work,
        ["view: cannot open a window on display ':99'"],
        env={"DISPLAY": ":99", "WAYLAND_DISPLAY": ""},
    )


@pytest.mark.parametrize(
    "exc, code, phrase",
    [
        (MemoryError("Unable to allocate 8 GiB"), 1, "error: out of memory (Unable to allocate 8 GiB)"),
        ("multi-line", 1, "FilterRuntimeError: first; second"),
        (
            UnicodeEncodeError("utf-8", "a\udcffb.obj", 1, 2, "surrogates not allowed"),
            1,
            "holds bytes that are not UTF-8 (b'\\xff')",
        ),
        (KeyError("bug"), 3, "internal error: KeyError"),
    ],
)
def test_the_cli_turns_every_failure_into_one_line(monkeypatch, capsys, exc, code, phrase):
    from toolkit.app import cli
    from toolkit.app.commands import check
    from toolkit.errors import FilterRuntimeError

    def fail(args):
        raise FilterRuntimeError("first\n  second\n") if exc == "multi-line" else exc

    monkeypatch.delenv("SYMSPHERE_DEBUG", raising=False)
    monkeypatch.setattr(check, "run", fail)
    assert cli.main(["check", "x.ply"]) == code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and phrase in err, err


def test_nothing_is_left_by_refused_runs(work):
    """The refusals above leave the folder as it was (the refused() helper checks each; here: the sizes)."""
    before = snapshot(work)
    code, lines = symsphere(
        ["gim", "a.ply", "--sphere", "s.ply", "--size", 8193, "-o", "g.exr", "--report", "r.json", "--preview", "p.png"], work
    )
    assert code == 1 and len(lines) == 1 and "8193x8193" in lines[0], lines
    assert snapshot(work) == before


@pytest.mark.parametrize("value", ["1e400", "nan", "0"])
def test_a_batch_timeout_that_is_not_a_finite_positive_number_is_a_usage_error(work, value):
    before = snapshot(work)
    code, lines = symsphere(["batch", GRAPH, "a.ply", "-o", "out", "--timeout", value], work)
    assert code == 2 and "argument --timeout" in lines[-1], lines
    assert snapshot(work) == before

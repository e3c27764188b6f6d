"""Progress on stderr: plain lines when it is not a terminal, a tqdm bar on one, nothing with --quiet."""

import io

import numpy as np
import pytest

from toolkit.app.cli import main
from toolkit.app.progress import BatchProgress, StageProgress, format_eta, progress_mode
from toolkit.io import write_mesh
from toolkit.shapes import ellipsoid, icosphere, torus


class FakeTerminal(io.StringIO):
    def isatty(self):
        return True


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    d = tmp_path_factory.mktemp("progress")
    write_mesh(ellipsoid((1.0, 0.7, 0.5), 2).replace(vertex_attrs={}), str(d / "ell.ply"))
    write_mesh(icosphere(2), str(d / "ico.ply"))
    write_mesh(torus(), str(d / "torus.ply"))
    return d


def test_param_prints_one_line_per_stage_when_stderr_is_no_terminal(inputs, tmp_path, capsys):
    assert main(["param", str(inputs / "ell.ply"), "-o", str(tmp_path / "s.ply")]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err[0] == "ell.ply: param:   0% symmetry_plane"
    stages = [line.split("% ", 1)[1] for line in err if "%" in line]
    assert stages[:3] == ["symmetry_plane", "symmetry_split (auto)", "hemisphere_map"] and "mobius" in stages
    percents = [int(line.split(":")[2].split("%")[0]) for line in err if "%" in line]
    assert percents == sorted(percents) and percents[-1] < 100
    assert err[-1].startswith("ell.ply: param: done in ")


def test_gim_size_search_lines(inputs, tmp_path, capsys):
    assert main(["gim", str(inputs / "ell.ply"), "-o", str(tmp_path / "g.exr"), "--error", "2%"]) == 0
    err = capsys.readouterr().err.splitlines()
    sizes = [line for line in err if line.startswith("ell.ply: gim: ") and "size " in line]
    assert sizes[0].endswith("size 3x3") and len(sizes) >= 2


def test_quiet_prints_nothing(inputs, tmp_path, capsys):
    assert main(["param", str(inputs / "ell.ply"), "-o", str(tmp_path / "s.ply"), "-q"]) == 0
    assert main(["gim", str(inputs / "ell.ply"), "-o", str(tmp_path / "g.exr"), "--size", "9", "-q"]) == 0
    assert capsys.readouterr().err == ""


def test_batch_lines_count_and_eta_and_quiet(inputs, tmp_path, capsys):
    from pathlib import Path

    graph = Path(__file__).resolve().parents[2] / "graphs" / "batch_repair.toml"
    args = ["batch", str(graph), str(inputs), "-o", str(tmp_path / "out"), "--workers", "1"]
    assert main(args) == 1  # the torus fails
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("[1/3] done ell.ply ") and ", ETA " in err[0]
    assert err[2].startswith("[3/3] failed torus.ply ") and "ETA" not in err[2] and "genus 1" in err[2]
    assert main([*args, "--force", "-q"]) == 1
    assert capsys.readouterr().err == ""


def test_bar_on_a_terminal():
    term = FakeTerminal()
    assert progress_mode(term) == "bar" and progress_mode(term, quiet=True) == "off"
    assert progress_mode(io.StringIO()) == "lines"
    with StageProgress("m: param", stream=term) as p:
        p(0.5, "quasi_harmonic_refine")
    text = term.getvalue()
    assert "m: param:  50%" in text and "quasi_harmonic_refine" in text
    bp = BatchProgress(stream=term)
    for k, status in enumerate(["done", "failed"], 1):
        bp({"input": f"/x/{k}.ply", "status": status, "message": "E: bad", "seconds": 0.1}, k, 2)
    text = term.getvalue()
    assert "2/2" in text and "failed=1" in text and "failed 2.ply: E: bad" in text


def test_lines_mode_dedupes_messages():
    out = io.StringIO()
    p = StageProgress("t", stream=out)
    for f in np.linspace(0, 0.9, 5):
        p(f, "same stage")
    p.close()
    lines = out.getvalue().splitlines()
    assert lines[0] == "t:   0% same stage" and len(lines) == 2 and lines[1].startswith("t: done in")


def test_format_eta():
    assert [format_eta(s) for s in (4.4, 65, 3720)] == ["4 s", "1 min 5 s", "1 h 2 min"]

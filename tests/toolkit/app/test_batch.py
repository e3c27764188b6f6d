import csv
import faulthandler
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from toolkit import shapes
from toolkit.app.batch import SIDECAR, bind_graph, expand_inputs, run_batch, run_one
from toolkit.app.cli import main
from toolkit.errors import GraphError, SymsphereError
from toolkit.graph import Graph
from toolkit.io import read_mesh, write_mesh
from toolkit.validate import topology

REPAIR_GRAPH = Path(__file__).resolve().parents[2] / "graphs" / "batch_repair.toml"


def _status(summary):
    return {r["name"]: r["status"] for r in summary.records}


def _temps(folder):
    return [p for p in Path(folder).rglob("*") if ".tmp" in p.name]


@pytest.fixture(scope="module")
def meshes(tmp_path_factory):
    """Three good analytic meshes (one OBJ: read through MeshLab in a child process), a torus (fails
    mesh_check) and a truncated PLY (fails to read)."""
    d = tmp_path_factory.mktemp("inputs")
    write_mesh(shapes.icosphere(1), d / "ball.obj")
    write_mesh(shapes.icosphere(2), d / "ico.ply")
    write_mesh(shapes.ellipsoid((1.0, 0.6, 0.3), 2), d / "ell.ply")
    write_mesh(shapes.torus(), d / "torus.ply")
    whole = (d / "ico.ply").read_bytes()
    (d / "cut.ply").write_bytes(whole[: len(whole) // 2])
    (d / "notes.txt").write_text("not a mesh")
    return d


@pytest.fixture(scope="module")
def local_run(meshes, tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    return run_batch(REPAIR_GRAPH, [meshes], out, workers=2), out


def test_expand_inputs(meshes, tmp_path):
    names = sorted(os.path.basename(p) for p in expand_inputs(meshes))
    assert names == ["ball.obj", "cut.ply", "ell.ply", "ico.ply", "torus.ply"]  # notes.txt is no mesh
    both = expand_inputs([str(meshes / "i*.ply"), str(meshes / "ico.ply"), str(meshes / "ell.ply")])
    assert [os.path.basename(p) for p in both] == ["ico.ply", "ell.ply"]  # unique, first-seen order
    with pytest.raises(SymsphereError, match="no such file"):
        expand_inputs([str(tmp_path / "absent.ply")])
    with pytest.raises(SymsphereError, match="matches no files"):
        expand_inputs([str(tmp_path / "*.obj")])


def test_bind_graph_rewrites_read_and_write(tmp_path):
    g = Graph.load(str(REPAIR_GRAPH))
    bound, outputs = bind_graph(g, "/data/bunny.obj", str(tmp_path / "bunny"))
    assert bound.nodes["scan"].params["path"] == "/data/bunny.obj"
    assert outputs == {"save": str(tmp_path / "bunny" / "repaired.ply")}
    assert bound.nodes["save"].params["path"] == outputs["save"]
    assert g.nodes["save"].params["path"] == "repaired.ply"  # the template is untouched
    g.add("scan2", "read", path="x.ply")
    with pytest.raises(GraphError, match="exactly one node of type 'read'"):
        bind_graph(g, "/data/bunny.obj", str(tmp_path))
    assert bind_graph(g, "/a.obj", str(tmp_path), input_node="scan2")[0].nodes["scan2"].params["path"] == "/a.obj"
    g2 = Graph().add("r", "read").add("w1", "write", ["r"], path="a/out.ply").add("w2", "write", ["r"], path="b/out.ply")
    with pytest.raises(GraphError, match="both write 'out.ply'"):
        bind_graph(g2, "/a.obj", str(tmp_path))
    g3 = Graph().add("r", "read").add("gi", "geometry_image", ["r"], path="sub/gim.exr").add("gi2", "geometry_image", ["r"])
    bound, outputs = bind_graph(g3, "/a.obj", str(tmp_path))
    assert outputs == {"gi": str(tmp_path / "gim.exr")}  # every declared writer; an unset optional path writes nothing
    assert bound.nodes["gi"].params["path"] == outputs["gi"] and "path" not in bound.nodes["gi2"].params


def test_local_batch_failures_stay_alone(meshes, local_run):
    summary, out = local_run
    assert _status(summary) == {"ball": "done", "cut": "failed", "ell": "done", "ico": "done", "torus": "failed"}
    assert not summary.ok
    recs = summary.by_name()
    assert recs["torus"]["message"].startswith("MeshValidationError: ") and "genus 1" in recs["torus"]["message"]
    assert recs["cut"]["message"].startswith("MeshIOError: ")
    assert "\n" not in recs["cut"]["message"]
    truth = {"ico": shapes.icosphere(2), "ell": shapes.ellipsoid((1.0, 0.6, 0.3), 2), "ball": shapes.icosphere(1)}
    for name, shape in truth.items():
        path = out / name / "repaired.ply"
        assert recs[name]["outputs"] == {"save": str(path)}
        written = read_mesh(path)
        assert topology(written).is_closed_genus0
        np.testing.assert_allclose(written.vertices, shape.vertices, atol=1e-6)  # repair keeps a clean mesh as is
        assert recs[name]["measures"]["scan.n_faces"] == shape.n_faces
        assert recs[name]["measures"]["check.topology.genus"] == 0
        assert recs[name]["input_sha256"] == hashlib.sha256(Path(recs[name]["input"]).read_bytes()).hexdigest()
        prov = json.loads((out / name / "repaired.ply.provenance.json").read_text())
        assert prov["resolved"]["path"] == str(path)
        assert (out / name / SIDECAR).exists()
    assert not (out / "torus" / "repaired.ply").exists() and not (out / "torus" / SIDECAR).exists()
    data = json.loads((out / "batch_summary.json").read_text())
    assert data["counts"] == {"done": 3, "failed": 2, "skipped": 0}
    rows = list(csv.DictReader((out / "batch_summary.csv").open()))
    assert [r["name"] for r in rows] == ["ball", "cut", "ell", "ico", "torus"]
    assert {r["name"]: r["scan.n_vertices"] for r in rows}["ico"] == str(shapes.icosphere(2).n_vertices)
    assert _temps(out) == []


def test_resume_skips_and_redoes_what_changed(meshes, tmp_path, capsys):
    ins = tmp_path / "in"
    ins.mkdir()
    for name in ("ico", "ell", "torus"):
        (ins / f"{name}.ply").write_bytes((meshes / f"{name}.ply").read_bytes())
    out = tmp_path / "out"
    args = ["batch", str(REPAIR_GRAPH), str(ins), "-o", str(out), "--workers", "1"]
    assert main(args) == 1
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("[1/3] done ell.ply ") and err[-1].startswith("[3/3] failed torus.ply ")
    before = (out / "ico" / "repaired.ply").stat().st_mtime_ns
    assert main(args) == 1
    assert "skipped ico.ply" in capsys.readouterr().err
    s = run_batch(REPAIR_GRAPH, [ins], out, workers=1)
    assert _status(s) == {"ell": "skipped", "ico": "skipped", "torus": "failed"}
    assert (out / "ico" / "repaired.ply").stat().st_mtime_ns == before
    assert s.by_name()["ico"]["measures"]["scan.n_faces"] == 320  # carried over from the sidecar
    # A changed input, a half-written output without sidecar and a changed parameter are redone.
    write_mesh(shapes.icosphere(1), ins / "ico.ply", force=True)
    (out / "ell" / SIDECAR).unlink()
    (out / "ell" / "repaired.ply").write_bytes(b"ply\nformat binary")
    (out / "ell" / ".repaired.abc.tmp.ply").write_bytes(b"junk")
    s = run_batch(REPAIR_GRAPH, [ins], out, workers=1)
    assert _status(s) == {"ell": "done", "ico": "done", "torus": "failed"}
    assert read_mesh(out / "ico" / "repaired.ply").n_faces == 80
    assert read_mesh(out / "ell" / "repaired.ply").n_faces == 320 and _temps(out) == []
    g = Graph.load(str(REPAIR_GRAPH))
    g.set("fixed", "max_hole_edges", 3)
    assert _status(run_batch(g, [ins], out, workers=1)) == {"ell": "done", "ico": "done", "torus": "failed"}
    assert _status(run_batch(g, [ins], out, workers=1, force=True))["ico"] == "done"


def crashing_run_one(task):
    """Like run_one, but the worker dies of SIGSEGV on inputs named crash*."""
    if task.name.startswith("crash"):
        faulthandler.disable()  # pytest's fault handler would dump the stack of the dying worker
        os.kill(os.getpid(), signal.SIGSEGV)
    return run_one(task)


def test_worker_crash_fails_only_its_input(meshes, tmp_path):
    ins = tmp_path / "in"
    ins.mkdir()
    for name in ("ico", "ell", "crash"):
        (ins / f"{name}.ply").write_bytes((meshes / "ico.ply").read_bytes())
    s = run_batch(REPAIR_GRAPH, [ins], tmp_path / "out", workers=2, _task_fn=crashing_run_one)
    assert _status(s) == {"crash": "failed", "ell": "done", "ico": "done"}
    assert s.by_name()["crash"]["message"] == "WorkerCrashed: the worker process died (signal SIGSEGV)"


def test_killed_batch_leaves_nothing_a_resume_accepts(meshes, tmp_path):
    ins = tmp_path / "in"
    ins.mkdir()
    for k in range(6):
        write_mesh(shapes.ellipsoid((1.0, 0.8 - 0.05 * k, 0.5), 4), ins / f"e{k}.ply")
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "toolkit.app.cli", "batch", str(REPAIR_GRAPH), str(ins), "-o", str(out), "--workers", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not list(out.glob(f"*/{SIDECAR}")) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.005)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)  # the driver and its pool worker
        proc.wait()
    finished = {p.parent.name for p in out.glob(f"*/{SIDECAR}")}
    assert finished, "the batch was killed before any input finished"
    for p in out.glob("*/repaired.ply"):
        assert read_mesh(p).n_faces == 5120  # a file under its final name is always complete
    resumed = run_batch(REPAIR_GRAPH, [ins], out, workers=1)
    status = _status(resumed)
    assert {n for n, s in status.items() if s == "skipped"} == finished
    assert set(status.values()) <= {"done", "skipped"} and len(status) == 6
    assert "done" in status.values(), "the batch finished before it was killed"
    assert _temps(out) == []


def test_dask_local_cluster_same_results(meshes, local_run, tmp_path):
    pytest.importorskip("distributed")
    summary, _ = local_run
    ins = tmp_path / "in"
    ins.mkdir()
    (ins / "crash.ply").write_bytes((meshes / "ico.ply").read_bytes())
    s = run_batch(REPAIR_GRAPH, [meshes, ins], tmp_path / "out", workers=2, dask="local", _task_fn=crashing_run_one)
    assert s.backend == "dask"
    crash = s.by_name().pop("crash")
    assert crash["status"] == "failed" and crash["message"].startswith("WorkerCrashed: ")
    got = [(r["name"], r["status"], r["message"], r["measures"]) for r in s.records if r["name"] != "crash"]
    assert got == [(r["name"], r["status"], r["message"], r["measures"]) for r in summary.records]
    for r in s.records:
        if r["status"] == "done":
            a = read_mesh(r["outputs"]["save"])
            b = read_mesh(summary.by_name()[r["name"]]["outputs"]["save"])
            assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    resumed = run_batch(REPAIR_GRAPH, [meshes], tmp_path / "out", workers=1)  # local pool resumes a Dask batch
    assert _status(resumed) == {"ball": "skipped", "cut": "failed", "ell": "skipped", "ico": "skipped", "torus": "failed"}


def hanging_run_one(task):
    """Like run_one, but never returns on inputs named hang*."""
    if task.name.startswith("hang"):
        time.sleep(3600)
    return run_one(task)


@pytest.mark.parametrize("dask", [None, "local"])
def test_an_input_that_hangs_times_out_and_the_summary_is_written(meshes, tmp_path, dask):
    ins = tmp_path / "in"
    ins.mkdir()
    for name in ("ico", "hang", "ell"):
        (ins / f"{name}.ply").write_bytes((meshes / "ico.ply").read_bytes())
    t0 = time.perf_counter()
    s = run_batch(REPAIR_GRAPH, [ins], tmp_path / "out", workers=2, dask=dask, timeout=8, _task_fn=hanging_run_one)
    assert time.perf_counter() - t0 < 300
    assert _status(s) == {"ell": "done", "hang": "failed", "ico": "done"}
    assert s.by_name()["hang"]["message"].startswith("Timeout: no result after 8 s")
    summary = json.loads((tmp_path / "out" / "batch_summary.json").read_text())
    assert summary["counts"] == {"done": 2, "failed": 1, "skipped": 0}


# ----------------------------------------------------------------------------- Dask: a real scheduler
REPO = Path(__file__).resolve().parents[3]
HEAP_MESSAGES = ("malloc_consolidate", "corrupted", "double free")


def _free_port():
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(proc):
    """Stop a process the test started, with its children (it leads its own session)."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


@pytest.fixture
def dask_scheduler(tmp_path):
    """``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1; yields (address, log files)."""
    pytest.importorskip("distributed")
    from distributed import Client

    exe = Path(sys.executable).with_name("dask")
    if not exe.exists():
        pytest.skip("no dask command beside the Python executable")
    address = f"tcp://127.0.0.1:{_free_port()}"
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(p for p in (str(REPO), os.environ.get("PYTHONPATH")) if p),
        "DASK_DISTRIBUTED__WORKER__DAEMON": "False",
    }  # the MeshLab reader runs in a child of the worker
    logs = [tmp_path / "scheduler.log", tmp_path / "worker0.log", tmp_path / "worker1.log"]
    cmds = [[str(exe), "scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1], "--no-dashboard"]]
    cmds += [
        [
            str(exe),
            "worker",
            address,
            "--host",
            "127.0.0.1",
            "--nworkers",
            "1",
            "--nthreads",
            "1",
            "--no-dashboard",
            "--name",
            f"w{k}",
        ]
        for k in range(2)
    ]
    procs = []
    try:
        for cmd, log in zip(cmds, logs):
            with open(log, "wb") as fh:
                procs.append(
                    subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, env=env, start_new_session=True, cwd=tmp_path)
                )
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=90)
        yield address, logs
    finally:
        for proc in reversed(procs):
            _stop(proc)


def test_dask_scheduler_address(meshes, local_run, dask_scheduler, tmp_path):
    from distributed import Client

    address, logs = dask_scheduler
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "toolkit.app.cli", "batch", str(REPAIR_GRAPH), str(meshes), "-o", str(out), "--dask", address],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=REPO,
    )
    assert proc.returncode == 1, proc.stderr  # cut.ply and torus.ply fail, as on the pool
    summary = json.loads((out / "batch_summary.json").read_text())
    assert summary["backend"] == "dask" and summary["workers"] == 2
    local, _ = local_run
    assert {r["name"]: (r["status"], r["measures"]) for r in summary["inputs"]} == {
        r["name"]: (r["status"], r["measures"]) for r in local.records
    }
    with Client(address, timeout="10s") as client:  # every worker got the preload plugin
        assert set(client.run(lambda dask_worker: "symsphere-preload" in dask_worker.plugins).values()) == {True}
    text = proc.stderr + "".join(log.read_text(errors="replace") for log in logs)
    assert not [m for m in HEAP_MESSAGES if m in text], text[-2000:]


def test_dask_unreachable_scheduler_fails_fast_and_writes_nothing(meshes, tmp_path):
    pytest.importorskip("distributed")
    out = tmp_path / "out"
    t0 = time.monotonic()
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "toolkit.app.cli",
            "batch",
            str(REPAIR_GRAPH),
            str(meshes),
            "-o",
            str(out),
            "--dask",
            f"tcp://127.0.0.1:{_free_port()}",
        ],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=REPO,
    )
    assert time.monotonic() - t0 < 10
    err = proc.stderr.strip().splitlines()
    assert proc.returncode == 1 and len(err) == 1 and "cannot reach the scheduler" in err[0], proc.stderr
    assert not out.exists()


def test_dask_client_reused_across_batches_largest_first(meshes, tmp_path):
    pytest.importorskip("distributed")
    from toolkit.app.batch import dask_client

    order = []
    with dask_client("local", 1) as client:
        for k in range(2):
            s = run_batch(
                REPAIR_GRAPH,
                [meshes],
                tmp_path / f"out{k}",
                workers=1,
                dask=client,
                progress=lambda r, i, n: order.append(r["name"]),
            )
            assert s.backend == "dask" and s.counts["done"] == 3
        assert client.status == "running"  # not closed by run_batch
    sizes = {os.path.splitext(p.name)[0]: p.stat().st_size for p in meshes.iterdir() if p.suffix != ".txt"}
    assert order[:5] == sorted(sizes, key=lambda n: -sizes[n])  # one worker: strictly largest first

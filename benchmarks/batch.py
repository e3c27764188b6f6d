"""Batch benchmark: wall time of one graph over a mesh collection, 1 vs 2 local workers, and Dask vs the pool.

Usage: ``python benchmarks/batch.py [--meshes FOLDER|GLOB|FILES...] [--graph G.toml] [--workers 1,2] [--no-dask]
[--limit N] [--repeat N]``

Meshes: ../shared/meshes/genus0 (or $SYMSPHERE_MESHES) by default (``--limit N`` keeps the N smallest files). Graph:
``tests/graphs/batch_parameterize.toml`` (repair + ``spherical_parameterize``) when that filter
exists, else ``tests/graphs/batch_repair.toml`` (check + repair). Every run writes into a fresh
temporary folder (nothing is skipped). ``cpu s`` is the sum of the per-input times measured in
the workers; ``speed-up`` is the 1-worker wall time over this row's. The machine may be
shared: the load average is printed before and after. The Dask row's wall time includes
starting the LocalCluster (``start s``, also printed on its own) and the workers' preload.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
DEFAULT_MESHES = os.path.join(os.path.dirname(REPO), "shared", "meshes", "genus0")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", nargs="+", default=[DEFAULT_MESHES], help="files, globs or folders")
    ap.add_argument("--graph", help="graph script (default: parameterization if available, else check+repair)")
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts for the local pool")
    ap.add_argument("--dask-workers", type=int, default=2, help="workers of the Dask LocalCluster run")
    ap.add_argument("--no-dask", action="store_true", help="skip the Dask LocalCluster run")
    ap.add_argument("--limit", type=int, default=0, help="keep only the N smallest mesh files")
    ap.add_argument(
        "--repeat",
        type=int,
        default=1,
        help="run the whole sequence N times, alternating backends (on a shared machine compare the best of each)",
    )
    args = ap.parse_args()

    sys.path.insert(0, REPO)
    from toolkit import registry
    from toolkit.app.batch import expand_inputs, run_batch

    graph = args.graph
    if graph is None:
        name = "batch_parameterize.toml" if "spherical_parameterize" in registry.ids() else "batch_repair.toml"
        graph = os.path.join(REPO, "tests", "graphs", name)
    files = expand_inputs(args.meshes)
    if args.limit:
        files = sorted(files, key=os.path.getsize)[: args.limit]
    print(
        f"graph {os.path.basename(graph)}, {len(files)} meshes, {os.cpu_count()} cores, "
        f"load average before {os.getloadavg()[0]:.2f}"
    )

    runs = [("pool", int(w)) for w in args.workers.split(",")]
    if not args.no_dask:
        try:
            import distributed  # noqa: F401

            runs.append(("dask", args.dask_workers))
        except ImportError:
            print("(dask.distributed not installed: no Dask run)")
    rows = []
    base = None
    for backend, workers in runs * max(1, args.repeat):
        start = 0.0
        with tempfile.TemporaryDirectory(prefix="symsphere-batch-bench-") as out:
            t = time.perf_counter()
            if backend == "dask":
                from toolkit.app.batch import dask_client

                with dask_client("local", workers) as client:
                    client.wait_for_workers(workers)
                    start = time.perf_counter() - t
                    s = run_batch(graph, files, out, workers=workers, dask=client)
            else:
                s = run_batch(graph, files, out, workers=workers)
            wall = time.perf_counter() - t
        cpu = sum(r["seconds"] for r in s.records)
        if base is None:
            base = wall
        c = s.counts
        rows.append((backend, workers, wall, start, cpu, base / wall, c["done"], c["failed"], os.getloadavg()[0]))
        failed = [f"{r['name']}: {r['message']}" for r in s.records if r["status"] == "failed"]
        for line in failed:
            print(f"  failed {line}")

    print(
        f"\n{'backend':8s} {'workers':>7s} {'wall s':>8s} {'start s':>8s} {'cpu s':>8s} {'speed-up':>8s} "
        f"{'done':>5s} {'failed':>6s} {'load':>5s}"
    )
    for backend, workers, wall, start, cpu, speed, done, failed, load in rows:
        print(f"{backend:8s} {workers:7d} {wall:8.2f} {start:8.2f} {cpu:8.2f} {speed:8.2f} {done:5d} {failed:6d} {load:5.2f}")
    pool: dict[int, float] = {}
    dask: dict[int, tuple[float, float]] = {}
    for backend, workers, wall, start, *_ in rows:  # the best run of each backend
        if backend == "pool":
            pool[workers] = min(pool.get(workers, wall), wall)
        elif wall < dask.get(workers, (float("inf"), 0.0))[0]:
            dask[workers] = (wall, start)
    for workers, (wall, start) in dask.items():
        if workers in pool:
            print(
                f"dask / pool wall time with {workers} workers, best runs: {wall / pool[workers]:.3f} "
                f"(cluster start {start:.2f} s of the Dask run)"
            )
    print(f"load average after {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

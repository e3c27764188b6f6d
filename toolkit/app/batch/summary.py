"""The batch summary: every input's record, written as ``batch_summary.json`` and ``.csv`` in the output folder."""

from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass, field
from typing import Any

from toolkit.io.jsonfile import write_json

__all__ = ["BatchSummary", "SUMMARY_NAME", "BATCH_SCHEMA"]


SUMMARY_NAME = "batch_summary"


BATCH_SCHEMA = 1


@dataclass
class BatchSummary:
    """The records of a batch (input order) and where the summary was written."""

    records: list[dict[str, Any]]
    outdir: str
    seconds: float = 0.0
    backend: str = "local"
    workers: int = 1
    paths: dict[str, str] = field(default_factory=dict)

    @property
    def counts(self) -> dict[str, int]:
        c = {"done": 0, "failed": 0, "skipped": 0}
        for r in self.records:
            c[r["status"]] = c.get(r["status"], 0) + 1
        return c

    @property
    def ok(self) -> bool:
        return self.counts["failed"] == 0

    def by_name(self) -> dict[str, dict[str, Any]]:
        return {r["name"]: r for r in self.records}

    def as_dict(self) -> dict[str, Any]:
        from toolkit import __version__

        return {
            "schema": BATCH_SCHEMA,
            "symsphere": __version__,
            "outdir": self.outdir,
            "backend": self.backend,
            "workers": self.workers,
            "seconds": self.seconds,
            "counts": self.counts,
            "inputs": self.records,
        }

    def write(self) -> dict[str, str]:
        """Write ``batch_summary.json`` and ``batch_summary.csv`` into the output folder (atomically)."""
        from toolkit.io.atomic import atomic_path

        json_path = os.path.join(self.outdir, f"{SUMMARY_NAME}.json")
        csv_path = os.path.join(self.outdir, f"{SUMMARY_NAME}.csv")
        write_json(json_path, self.as_dict())
        keys = sorted({k for r in self.records for k in r["measures"]})
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(["input", "name", "status", "message", "seconds", *keys, "outputs"])
        for r in self.records:
            w.writerow(
                [
                    r["input"],
                    r["name"],
                    r["status"],
                    r["message"],
                    f"{r['seconds']:.3f}",
                    *[r["measures"].get(k, "") for k in keys],
                    ";".join(r["outputs"].values()),
                ]
            )
        with atomic_path(csv_path, force=True) as tmp:
            with open(tmp, "w", encoding="utf-8", errors="surrogateescape", newline="") as fh:
                fh.write(buf.getvalue())
        self.paths = {"json": json_path, "csv": csv_path}
        return self.paths

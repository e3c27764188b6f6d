"""Content-addressed cache of node results (Hamilton's key, with an explicit filter version).

Key = sha256 of (filter id, filter version, symsphere version, canonical resolved params,
input mesh fingerprints). Readers, writers and filters that write files are never cached.
Results live in memory (a small LRU) and, when a folder is given, on disk as pickles
written atomically.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
from collections import OrderedDict
from typing import Any

from toolkit import __version__
from toolkit.io.jsonfile import json_value
from toolkit.mesh import Mesh

__all__ = ["Cache", "cache_key", "cacheable"]


def cacheable(spec: Any) -> bool:
    return spec.category != "io" and not spec.sink and not spec.writes and bool(spec.inputs)


def cache_key(spec: Any, resolved: dict[str, Any], inputs: list[Mesh]) -> str:
    payload = json.dumps({
        "filter": spec.id, "version": spec.version, "symsphere": __version__,
        "params": resolved, "inputs": [m.fingerprint for m in inputs],
    }, sort_keys=True, default=json_value)
    return hashlib.sha256(payload.encode()).hexdigest()


class Cache:
    """``get(key)`` / ``put(key, value)``; ``folder=None`` keeps results in memory only."""

    def __init__(self, folder: str | None = None, max_items: int = 16) -> None:
        self.folder = folder
        self.max_items = max_items
        self._memory: OrderedDict[str, Any] = OrderedDict()
        self.hits = 0
        self.misses = 0

    def _path(self, key: str) -> str:
        return os.path.join(self.folder or "", key[:2], f"{key}.pkl")

    def get(self, key: str) -> Any | None:
        if key in self._memory:
            self._memory.move_to_end(key)
            self.hits += 1
            return self._memory[key]
        if self.folder and os.path.exists(self._path(key)):
            with open(self._path(key), "rb") as fh:
                value = pickle.load(fh)
            self._remember(key, value)
            self.hits += 1
            return value
        self.misses += 1
        return None

    def put(self, key: str, value: Any) -> None:
        self._remember(key, value)
        if self.folder:
            path = self._path(key)
            os.makedirs(os.path.dirname(path), exist_ok=True)
            tmp = f"{path}.tmp{os.getpid()}"
            with open(tmp, "wb") as fh:
                pickle.dump(value, fh, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp, path)

    def _remember(self, key: str, value: Any) -> None:
        self._memory[key] = value
        self._memory.move_to_end(key)
        while len(self._memory) > self.max_items:
            self._memory.popitem(last=False)

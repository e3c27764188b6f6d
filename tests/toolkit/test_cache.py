"""The disk cache holds plain data only: exact round trips, and bad entries warn and miss, never run."""

import hashlib
import io
import json
import pickle

import numpy as np
import pytest

from toolkit import shapes
from toolkit.app.cli import main
from toolkit.cache import Cache, CacheWarning
from toolkit.io import write_mesh
from toolkit.mesh import Mesh
from toolkit.params import Pct

KEY = "ab" + "0" * 62


def _mesh() -> Mesh:
    s = shapes.icosphere(1)
    n, m = s.n_vertices, s.n_faces
    image = np.arange(2 * 2 * 3, dtype=np.float32).reshape(2, 2, 3)
    image.setflags(write=False)
    return Mesh(
        s.vertices,
        s.faces,
        vertex_attrs={
            "sphere": s.vertices / np.linalg.norm(s.vertices, axis=1, keepdims=True),
            "seam": np.arange(n) % 3 == 0,
            "half": (np.arange(n) % 2).astype(np.int8),
        },
        face_attrs={"half": (np.arange(m) % 2).astype(np.int8)},
        meta={
            "source": "ball.ply",
            "seam_loop": [0, 5, 7],
            "symmetry_plane": {"normal": (0.0, 0.0, 1.0)},
            "geometry_image": {"array": image, "channels": ["x", "y", "z"], "scale": np.float32(0.5)},
            "odd_keys": {1: "int key", "__cache__": "a key that looks like a tag"},
        },
    )


def _value():
    report = {
        "seconds": 0.25,
        "params": {"step": Pct(0.2), "iterations": 20},
        "resolved": {"step": 0.0041},
        "energy": [np.float64(1.5), float("nan"), -0.0],
        "flags": np.array([True, False]),
    }
    return _mesh(), report


def _same(a, b):
    """Equal values of equal types, arrays compared by dtype, shape, bytes and writeability."""
    assert type(a) is type(b), (a, b)
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
        assert a.flags.writeable == b.flags.writeable
    elif isinstance(a, dict):
        assert list(a) == list(b)
        for k in a:
            _same(a[k], b[k])
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _same(x, y)
    elif isinstance(a, float) and np.isnan(a):
        assert np.isnan(b)
    elif isinstance(a, float):
        assert a == b and np.copysign(1, a) == np.copysign(1, b)
    else:
        assert a == b


def _store(tmp_path, value=None):
    folder = tmp_path / "cache"
    Cache(str(folder)).put(KEY, value or _value())
    return folder, folder / KEY[:2] / KEY


def _reload(folder):
    return Cache(str(folder)).get(KEY)  # a new Cache: nothing in memory, as in a new process


class _RunsCode:
    """Unpickling this creates ``path``: the stand-in for ``os.system``."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def _rehash(entry, name):
    manifest = json.loads((entry / "entry.json").read_text())
    manifest["files"][name] = hashlib.sha256((entry / name).read_bytes()).hexdigest()
    (entry / "entry.json").write_text(json.dumps(manifest))


def _miss_with_warning(folder, match):
    with pytest.warns(CacheWarning, match=match) as record:
        assert _reload(folder) is None
    assert len(record) == 1 and "\n" not in str(record[0].message)


def test_round_trip_is_indistinguishable(tmp_path):
    mesh, report = _value()
    folder, entry = _store(tmp_path, (mesh, report))
    assert sorted(p.name for p in entry.iterdir()) == ["arrays.npz", "data.json", "entry.json"]
    back, back_report = _reload(folder)
    assert back.fingerprint == mesh.fingerprint
    assert list(back.vertex_attrs) == list(mesh.vertex_attrs) and list(back.face_attrs) == list(mesh.face_attrs)
    _same(mesh.meta, back.meta)
    _same(report, back_report)


def test_port_dict_round_trip(tmp_path):
    a, b = _mesh(), shapes.icosphere(0)
    folder, _ = _store(tmp_path, ({"left": a, "right": b}, {"n": 2}))
    out, report = _reload(folder)
    assert list(out) == ["left", "right"] and report == {"n": 2}
    assert out["left"].fingerprint == a.fingerprint and out["right"].fingerprint == b.fingerprint


def test_rewriting_an_entry_replaces_it_whole(tmp_path):
    folder, entry = _store(tmp_path)
    Cache(str(folder)).put(KEY, ({"only": shapes.icosphere(0)}, {"n": 1}))  # renamed over the old one
    out, report = _reload(folder)
    assert list(out) == ["only"] and report == {"n": 1}
    assert [p.name for p in entry.parent.iterdir()] == [KEY]  # no temporary or set-aside folders left


def test_unstorable_value_stays_in_memory_only(tmp_path):
    folder = tmp_path / "cache"
    cache = Cache(str(folder))
    value = (_mesh(), {"solver": object()})
    cache.put(KEY, value)
    assert cache.get(KEY) is value
    assert not folder.exists() or not any(folder.rglob("entry.json"))
    assert _reload(folder) is None


def test_planted_pickle_never_runs(tmp_path):
    marker = tmp_path / "ran"
    payload = pickle.dumps(_RunsCode(marker))
    pickle.loads(payload)  # the payload is live: unpickling it does create the marker
    assert marker.exists()
    marker.unlink()
    folder, entry = _store(tmp_path)

    # a pickle in place of the npz, with its hash recorded so only allow_pickle=False stops it
    (entry / "arrays.npz").write_bytes(payload)
    _rehash(entry, "arrays.npz")
    _miss_with_warning(folder, "arrays.npz|pickled")
    # an npz whose array holds the object (an object array), hash recorded too
    buf = io.BytesIO()
    np.savez(buf, a0=np.array([_RunsCode(marker)], dtype=object), allow_pickle=True)
    (entry / "arrays.npz").write_bytes(buf.getvalue())
    _rehash(entry, "arrays.npz")
    _miss_with_warning(folder, "pickle|object")
    # a pickle as the manifest, and a pickle planted under the entry's own name
    (entry / "entry.json").write_bytes(payload)
    _miss_with_warning(folder, "entry.json is not JSON")
    for child in entry.iterdir():
        child.unlink()
    entry.rmdir()
    entry.write_bytes(payload)
    _miss_with_warning(folder, "not an entry folder")
    assert not marker.exists()

    # recomputing replaces the planted file with a good entry
    cache = Cache(str(folder))
    cache.put(KEY, _value())
    assert entry.is_dir() and _reload(folder)[0].fingerprint == _mesh().fingerprint
    assert not marker.exists()


def test_truncated_npz_misses(tmp_path):
    folder, entry = _store(tmp_path)
    data = (entry / "arrays.npz").read_bytes()
    (entry / "arrays.npz").write_bytes(data[: len(data) // 2])
    _miss_with_warning(folder, "arrays.npz: sha256 does not match")
    _rehash(entry, "arrays.npz")  # even with a matching hash the npz does not load
    _miss_with_warning(folder, "zip|File|Error")


def test_edited_json_misses(tmp_path):
    folder, entry = _store(tmp_path)
    text = (entry / "data.json").read_text()
    (entry / "data.json").write_text(text.replace("ball.ply", "bust.ply"))
    _miss_with_warning(folder, "data.json: sha256 does not match")
    _rehash(entry, "data.json")
    assert _reload(folder)[0].meta["source"] == "bust.ply"  # the hash checks integrity, not authorship
    (entry / "data.json").write_text(text[:-10])
    _rehash(entry, "data.json")
    _miss_with_warning(folder, "JSONDecodeError")
    (entry / "entry.json").write_text("{not json")
    _miss_with_warning(folder, "entry.json is not JSON")


def test_hash_mismatch_missing_file_and_foreign_entry_miss(tmp_path):
    folder, entry = _store(tmp_path)
    manifest = json.loads((entry / "entry.json").read_text())
    bad = {**manifest, "files": {**manifest["files"], "arrays.npz": "0" * 64}}
    (entry / "entry.json").write_text(json.dumps(bad))
    _miss_with_warning(folder, "arrays.npz: sha256 does not match")
    (entry / "entry.json").write_text(json.dumps({**manifest, "key": "cd" + "1" * 62}))
    _miss_with_warning(folder, "foreign entry")
    (entry / "entry.json").write_text(json.dumps(manifest))
    assert _reload(folder) is not None
    (entry / "data.json").unlink()
    _miss_with_warning(folder, "data.json is missing")


def test_bad_entry_counts_as_miss_and_is_recomputed(tmp_path):
    folder, entry = _store(tmp_path)
    (entry / "arrays.npz").write_bytes(b"junk")
    cache = Cache(str(folder))
    with pytest.warns(CacheWarning):
        assert cache.get(KEY) is None
    assert (cache.hits, cache.misses) == (0, 1)
    cache.put(KEY, _value())
    assert _reload(folder)[0].fingerprint == _mesh().fingerprint


def test_cli_run_hits_cache_on_second_run(tmp_path, capsys):
    write_mesh(shapes.icosphere(2), tmp_path / "ball.ply")
    (tmp_path / "g.toml").write_text(
        '[[node]]\nid = "scan"\ntype = "read"\nparams = { path = "ball.ply" }\n'
        '[[node]]\nid = "fixed"\ntype = "mesh_repair"\ninputs = ["scan"]\nparams = { max_hole_edges = 5 }\n'
    )
    runs = []
    for name in ("r1.json", "r2.json"):
        assert (
            main(["run", str(tmp_path / "g.toml"), "--cache", str(tmp_path / "cache"), "-q", "--report", str(tmp_path / name)])
            == 0
        )
        runs.append(json.loads((tmp_path / name).read_text())["nodes"]["fixed"])
    first, second = runs
    assert not first.get("cached") and second["cached"] is True
    assert {k: v for k, v in first.items() if k not in ("cached", "run_seconds")} == {
        k: v for k, v in second.items() if k not in ("cached", "run_seconds")
    }
    assert len(list((tmp_path / "cache").rglob("entry.json"))) == 1


def test_a_file_a_parameter_reads_is_part_of_the_key(tmp_path):
    """Editing a landmark list in place is a new input: the node's key changes with the file's bytes."""
    from toolkit import registry
    from toolkit.cache import cache_key

    spec = registry.get("sphere_align")
    mesh = shapes.icosphere(1)
    pairs = tmp_path / "pairs.csv"
    pairs.write_text("0,0\n")
    params = {"signal": "position", "rotations": 64, "sample_level": 1, "landmarks": str(pairs)}
    first = cache_key(spec, params, [mesh, mesh])
    assert cache_key(spec, params, [mesh, mesh]) == first
    pairs.write_text("0,1\n")
    assert cache_key(spec, params, [mesh, mesh]) != first
    # without a file the key is what it was before files counted
    plain = dict(params, landmarks="")
    expect = {"filter": spec.id, "version": spec.version, "params": plain, "inputs": [[mesh.fingerprint, mesh.meta]] * 2}
    from toolkit import __version__
    from toolkit.io.jsonfile import json_value

    expect["symsphere"] = __version__
    text = json.dumps(expect, sort_keys=True, default=json_value)
    assert cache_key(spec, plain, [mesh, mesh]) == hashlib.sha256(text.encode()).hexdigest()

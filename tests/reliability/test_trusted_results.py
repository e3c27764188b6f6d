"""Results are verified where they are trusted: nothing silently wrong reaches an output.

A ``--sphere`` file must be a bijection (no flipped face and total solid angle 4π), ``check``
and every command agree on what a valid mesh is, a cache entry on disk is re-checked before
it is used, a MeshLab selection reaches the next MeshLab node, and the reported Hausdorff
distance is an upper bound of an exact one. Each command case asserts the exit code, one
line on stderr and that nothing was written or changed.
"""

import re

import numpy as np
import pytest

from toolkit import shapes
from toolkit.app.cli import main
from toolkit.io import read_mesh, write_mesh
from toolkit.measures import solid_angle_ratio
from toolkit.mesh import Mesh
from toolkit.triangles import flipped_faces


def _snapshot(folder):
    return {p.name: p.read_bytes() if p.is_file() else None for p in sorted(folder.rglob("*"))}


PROGRESS = re.compile(r"^(\S+: (param|gim): |\s+[\w ]+: [\d.]+ s$)")  # progress lines on a non-terminal


def _fails(argv, capsys, *phrases):
    code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip() and not PROGRESS.match(line)]
    assert code == 1, captured.err
    assert len(lines) == 1, captured.err
    for phrase in phrases:
        assert phrase in lines[0], lines[0]
    return lines[0]


def _pole_up(level=3):
    """A unit icosphere rotated so that its vertex 0 sits on the north pole (and its antipode on the south)."""
    m = shapes.icosphere(level)
    v = m.vertices / np.linalg.norm(m.vertices, axis=1, keepdims=True)
    a, z = v[0], np.array([0.0, 0.0, 1.0])
    axis = np.cross(a, z)
    s, c = np.linalg.norm(axis), float(a @ z)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rot = np.eye(3) + k + k @ k * ((1 - c) / s**2)
    return Mesh(v @ rot.T, m.faces)


def _squared(points):
    """The degree-2 branched cover ``w -> w²`` of the Riemann sphere (branch points at the poles)."""
    theta = np.arccos(np.clip(points[:, 2], -1.0, 1.0))
    phi = np.arctan2(points[:, 1], points[:, 0])
    t2 = 2.0 * np.arctan(np.tan(theta / 2.0) ** 2)
    return np.column_stack([np.sin(t2) * np.cos(2 * phi), np.sin(t2) * np.sin(2 * phi), np.cos(t2)])


@pytest.fixture()
def double_cover(tmp_path):
    ball = _pole_up(3)
    cover = _squared(ball.vertices)
    # the premise: locally every face is fine, globally the map wraps the sphere twice
    assert not flipped_faces(cover, ball.faces).any()
    assert solid_angle_ratio(cover, ball.faces) == pytest.approx(2.0, abs=1e-9)
    write_mesh(ball, str(tmp_path / "ball.ply"))
    write_mesh(Mesh(cover, ball.faces), str(tmp_path / "twice.ply"))
    return tmp_path


@pytest.mark.parametrize(
    "argv",
    [
        ["remesh", "ball.ply", "--sphere", "twice.ply", "--level", "2", "-o", "r.ply"],
        ["gim", "ball.ply", "--sphere", "twice.ply", "--size", "17", "-o", "g.exr"],
        ["render", "ball.ply", "--sphere", "twice.ply", "--kind", "area", "-o", "p.png"],
        ["report", "ball.ply", "--sphere", "twice.ply", "-o", "rep"],
    ],
)
def test_a_sphere_that_covers_twice_is_refused(double_cover, capsys, monkeypatch, argv):
    monkeypatch.chdir(double_cover)
    before = _snapshot(double_cover)
    _fails(argv, capsys, "add up to 2 x 4π, not 4π", "cover the sphere 2 times")
    assert _snapshot(double_cover) == before


def test_the_same_faces_covering_once_are_accepted(double_cover, capsys, monkeypatch):
    # the refusal is about the cover, not the mesh: its own positions are a valid sphere
    monkeypatch.chdir(double_cover)
    assert main(["remesh", "ball.ply", "--sphere", "ball.ply", "--level", "1", "-o", "r.ply"]) == 0
    assert read_mesh(double_cover / "r.ply").n_faces == 80


# ------------------------------------------------------------- check and param agree
def _tetra_plus(extra):
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    f = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]])
    return Mesh(np.vstack([v, extra]) if len(extra) else v, f)


AGREE = {
    # name: (mesh, phrase both commands name)
    "vertex_in_no_face": (lambda: _tetra_plus([[5.0, 5.0, 5.0]]), "1 of 5 vertices belong to no face (first 4)"),
    "scale_beyond_float64": (
        lambda: Mesh(shapes.icosphere(2).vertices * 1e60, shapes.icosphere(2).faces),
        "bounding-box diagonal = 3.46e+60: must be within",
    ),
    "inward": (lambda: Mesh(shapes.icosphere(1).vertices, shapes.icosphere(1).faces[:, ::-1]), "faces point inward"),
}


@pytest.mark.parametrize("name", sorted(AGREE))
def test_check_refuses_what_param_refuses(tmp_path, capsys, monkeypatch, name):
    build, phrase = AGREE[name]
    monkeypatch.chdir(tmp_path)
    write_mesh(build(), str(tmp_path / "m.obj"))
    before = _snapshot(tmp_path)
    _fails(["check", "m.obj"], capsys, phrase)
    _fails(["param", "m.obj", "-o", "s.ply"], capsys, phrase)
    assert _snapshot(tmp_path) == before


# ------------------------------------------------------------- MeshLab selection
def _meshlab_session(mesh, steps):
    """The same MeshLab filters run one after the other in one pymeshlab MeshSet."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=mesh.vertices, face_matrix=mesh.faces.astype(np.int32)))
    for name, params in steps:
        ms.apply_filter(name, **params)
    m = ms.current_mesh()
    return np.asarray(m.vertex_matrix()), np.asarray(m.face_matrix())


@pytest.mark.parametrize(
    "steps",
    [
        [
            ("compute_selection_by_condition_per_face", {"condselect": "(x0 > 0) && (x1 > 0) && (x2 > 0)"}),
            ("meshing_remove_selected_faces", {}),
        ],
        [("compute_selection_by_condition_per_vertex", {"condselect": "z > 0.5"}), ("meshing_remove_selected_vertices", {})],
        [
            ("compute_selection_by_condition_per_face", {"condselect": "y0 > 0.3"}),
            ("compute_selection_by_condition_per_vertex", {"condselect": "x > 0"}),
            ("meshing_remove_selected_vertices", {}),
        ],
    ],
)
def test_a_meshlab_selection_reaches_the_next_meshlab_node(tmp_path, steps):
    pytest.importorskip("pymeshlab")
    from toolkit.graph import Graph

    ball = shapes.icosphere(2)
    write_mesh(ball, str(tmp_path / "ball.ply"))
    g = Graph().add("n0", "read", path=str(tmp_path / "ball.ply"))
    for i, (name, params) in enumerate(steps, start=1):
        g.add(f"n{i}", f"meshlab.{name}", [f"n{i - 1}"], **params)
    out = g.run().mesh(f"n{len(steps)}")
    v, f = _meshlab_session(ball, steps)
    assert 0 < len(f) < ball.n_faces  # the premise: MeshLab removed some, not all
    np.testing.assert_array_equal(out.vertices, v)
    np.testing.assert_array_equal(out.faces, f)


# ------------------------------------------------------------- cache entries
PARAM_GRAPH = (
    'schema = 1\n[[node]]\nid = "scan"\ntype = "read"\nparams = { path = "e.ply" }\n'
    '[[node]]\nid = "param"\ntype = "spherical_parameterize"\ninputs = ["scan"]\n'
    '[[node]]\nid = "save"\ntype = "write"\ninputs = ["param"]\nparams = { path = "s.ply" }\n'
)


@pytest.fixture()
def cached(tmp_path):
    """A folder whose cache holds the parameterization of an ellipsoid, and that parameterization."""
    e = shapes.ellipsoid((1.0, 0.7, 0.5), 2)
    write_mesh(e.replace(vertex_attrs={}), str(tmp_path / "e.ply"))
    (tmp_path / "g.toml").write_text(PARAM_GRAPH)
    assert main(["run", str(tmp_path / "g.toml"), "--cache", str(tmp_path / "cache"), "-q"]) == 0
    good = read_mesh(tmp_path / "s.ply")
    (tmp_path / "s.ply").unlink()
    (tmp_path / "s.ply.provenance.json").unlink()
    return tmp_path, good


def _entry(cache_dir):
    (entry,) = [p.parent for p in cache_dir.rglob("entry.json")]
    return entry


def _rewrite(entry, change_arrays=None, change_data=None):
    """Rewrite an entry as a forger would: new contents, consistent hashes in its manifest."""
    import hashlib
    import io
    import json

    data = json.loads((entry / "data.json").read_text())
    mesh = data["outputs"]["meshes"][0]
    names = {"vertices": mesh["vertices"], "faces": mesh["faces"], **dict(mesh["vertex_attrs"])}
    if change_arrays:
        with np.load(entry / "arrays.npz") as npz:
            arrays = {k: npz[k] for k in npz.files}
        change_arrays(arrays, names)
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        (entry / "arrays.npz").write_bytes(buf.getvalue())
    if change_data:
        change_data(data)
        (entry / "data.json").write_text(json.dumps(data))
    manifest = json.loads((entry / "entry.json").read_text())
    for name in ("arrays.npz", "data.json"):
        manifest["files"][name] = hashlib.sha256((entry / name).read_bytes()).hexdigest()
    (entry / "entry.json").write_text(json.dumps(manifest))


def _reversed_faces(arrays, names):
    arrays[names["faces"]] = arrays[names["faces"]][:, ::-1].copy()


def _mirrored_sphere(arrays, names):
    arrays[names["sphere"]] = arrays[names["sphere"]] * [1.0, 1.0, -1.0]


def _squared_about(points, a, b):
    """A degree-2 branched cover of the sphere with its branch points at vertices ``a`` and ``b``.

    Stereographic coordinate from ``points[a]`` (so ``a`` goes to ∞), translated so ``b`` sits at 0,
    then ``w -> w²``: conformal away from two vertices, so no face flips wherever the map is turned.
    """
    n = points[a] / np.linalg.norm(points[a])
    e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    frame = np.stack([e1, np.cross(n, e1), n])  # rows: x, y, and the old point a as the north pole
    p = points @ frame.T
    with np.errstate(divide="ignore", invalid="ignore"):
        w = (p[:, 0] + 1j * p[:, 1]) / (1.0 - p[:, 2])
        w = (w - w[b]) ** 2
        r2 = np.abs(w) ** 2
        q = np.column_stack([2 * w.real, 2 * w.imag, r2 - 1.0]) / (r2 + 1.0)[:, None]
    q[a] = (0.0, 0.0, 1.0)
    return q @ frame


def _sphere_twice(arrays, names):
    sphere, faces = arrays[names["sphere"]], arrays[names["faces"]]
    a, b = faces[0, 0], faces[-1, 0]
    cover = _squared_about(sphere, a, b)
    # the premise: locally every face is fine, globally the map wraps the sphere twice
    assert not flipped_faces(cover, faces).any()
    assert solid_angle_ratio(cover, faces) == pytest.approx(2.0, abs=1e-9)
    arrays[names["sphere"]] = cover


def _moved_vertex(arrays, names):
    v = arrays[names["vertices"]].copy()
    v[7] += 0.25
    arrays[names["vertices"]] = v


FORGERIES = {
    "every_face_flipped": (_reversed_faces, "320 of 320 faces flipped on the sphere, the report says 0"),
    "sphere_mirrored": (_mirrored_sphere, "faces flipped on the sphere, the report says 0"),
    "sphere_covering_twice": (_sphere_twice, "solid angles add up to 2 x 4π, not 4π"),
    "surface_moved": (_moved_vertex, "vertices or faces differ from the input's"),
}


@pytest.mark.parametrize("name", sorted(FORGERIES))
def test_a_forged_cache_entry_is_ignored_and_recomputed(cached, name):
    from toolkit.cache import CacheWarning

    work, good = cached
    change, why = FORGERIES[name]
    _rewrite(_entry(work / "cache"), change)
    with pytest.warns(CacheWarning, match=why):
        assert main(["run", str(work / "g.toml"), "--cache", str(work / "cache"), "-q"]) == 0
    out = read_mesh(work / "s.ply")
    np.testing.assert_array_equal(out.faces, good.faces)
    np.testing.assert_array_equal(out.vertices, good.vertices)
    assert not flipped_faces(out.vertices, out.faces).any()
    assert solid_angle_ratio(out.vertices, out.faces) == pytest.approx(1.0, abs=1e-9)


def test_a_forged_report_is_caught_by_its_own_numbers(cached):
    from toolkit.cache import CacheWarning

    work, _ = cached

    def claim(data):
        data["report"]["final"]["solid_angle_ratio"] = 1.25

    _rewrite(_entry(work / "cache"), change_data=claim)
    with pytest.warns(CacheWarning, match="the report says 1.25"):
        assert main(["run", str(work / "g.toml"), "--cache", str(work / "cache"), "-q"]) == 0


def test_an_intact_entry_is_used_without_a_warning(cached):
    import warnings

    work, good = cached
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert main(["run", str(work / "g.toml"), "--cache", str(work / "cache"), "-q", "--report", str(work / "r.json")]) == 0
    import json

    assert json.loads((work / "r.json").read_text())["nodes"]["param"]["cached"] is True
    np.testing.assert_array_equal(read_mesh(work / "s.ply").vertices, good.vertices)


def _deflated_npz(arrays):
    import io
    import zipfile

    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, arr in arrays.items():
            member = io.BytesIO()
            np.lib.format.write_array(member, arr)
            zf.writestr(name + ".npy", member.getvalue())
    return buf.getvalue()


def test_a_small_entry_declaring_a_huge_array_is_refused_before_decompressing(cached):
    import tracemalloc

    from toolkit.cache import CacheWarning

    work, _ = cached
    entry = _entry(work / "cache")
    with np.load(entry / "arrays.npz") as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["a0"] = np.zeros((4_000_000, 3))  # 96 MB of zeros deflate to about 100 kB
    blob = _deflated_npz(arrays)
    del arrays
    assert len(blob) < 1_000_000  # the premise: a small file
    (entry / "arrays.npz").write_bytes(blob)
    _rewrite(entry)  # the hashes of the new file
    tracemalloc.start()
    with pytest.warns(CacheWarning, match="declares 960[0-9]{5} bytes of arrays in a [0-9]+-byte file"):
        assert main(["run", str(work / "g.toml"), "--cache", str(work / "cache"), "-q"]) == 0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 30_000_000


def test_an_npy_header_declaring_more_than_its_member_holds_is_refused(cached):
    import io
    import zipfile

    from toolkit.cache import CacheWarning

    work, _ = cached
    entry = _entry(work / "cache")
    with np.load(entry / "arrays.npz") as npz:
        arrays = {k: npz[k] for k in npz.files}
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_STORED) as zf:
        for name, arr in arrays.items():
            member = io.BytesIO()
            if name == "a0":  # a header of 24 GB before 8 bytes of data: numpy would allocate the header's shape
                np.lib.format.write_array_header_1_0(member, {"descr": "<f8", "fortran_order": False, "shape": (10**9, 3)})
                member.write(b"\0" * 8)
            else:
                np.lib.format.write_array(member, arr)
            zf.writestr(name + ".npy", member.getvalue())
    (entry / "arrays.npz").write_bytes(buf.getvalue())
    _rewrite(entry)
    with pytest.warns(CacheWarning, match=r"a0.npy declares shape \(1000000000, 3\) of float64 = 24000000000 bytes"):
        assert main(["run", str(work / "g.toml"), "--cache", str(work / "cache"), "-q"]) == 0


REMESH_GRAPH = (
    'schema = 1\n[[node]]\nid = "scan"\ntype = "read"\nparams = { path = "e.ply" }\n'
    '[[node]]\nid = "remeshed"\ntype = "remesh_uniform"\ninputs = ["scan"]\nparams = { level = 2 }\n'
    '[[node]]\nid = "save"\ntype = "write"\ninputs = ["remeshed"]\nparams = { path = "r.ply" }\n'
)


def _dropped_face(arrays, names):
    arrays[names["faces"]] = arrays[names["faces"]][:-1].copy()


def _sphere_of_a_rotated_copy(arrays, names):
    s = arrays[names["sphere"]]
    arrays[names["sphere"]] = s[:, [1, 2, 0]] * [1.0, 1.0, -1.0]  # a reflection: every face flips


@pytest.mark.parametrize(
    "change, why",
    [
        (_dropped_face, "solid angles add up to 0.996"),
        (_sphere_of_a_rotated_copy, "320 of 320 faces flipped on the sphere"),
    ],
)
def test_a_forged_remesh_entry_is_ignored(tmp_path, change, why):
    import warnings

    from toolkit.cache import CacheWarning

    write_mesh(shapes.ellipsoid((1.0, 0.7, 0.5), 2), str(tmp_path / "e.ply"))  # carries its sphere
    (tmp_path / "g.toml").write_text(REMESH_GRAPH)
    argv = ["run", str(tmp_path / "g.toml"), "--cache", str(tmp_path / "cache"), "-q", "--force"]
    assert main(argv) == 0
    good = read_mesh(tmp_path / "r.ply")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert main(argv) == 0  # an intact remesh entry passes its checks
    _rewrite(_entry(tmp_path / "cache"), change)
    with pytest.warns(CacheWarning, match=why):
        assert main(argv) == 0
    again = read_mesh(tmp_path / "r.ply")
    np.testing.assert_array_equal(again.faces, good.faces)
    np.testing.assert_array_equal(again.vertices, good.vertices)


# ------------------------------------------------------------- error bounds
def _dense_max(src, dst, g):
    """Largest exact point-to-triangle distance from a dense barycentric grid on ``src`` to ``dst``."""
    from toolkit.distance import ClosestPoints

    i, j = np.meshgrid(np.arange(g + 1), np.arange(g + 1))
    keep = i + j <= g
    bary = np.stack([i[keep], j[keep], g - i[keep] - j[keep]], axis=1) / g
    pts = np.einsum("kc,mcd->mkd", bary, src.vertices[src.faces]).reshape(-1, 3)
    return float(ClosestPoints(dst.vertices, dst.faces).query(pts)[0].max())


@pytest.mark.parametrize("pct", ["0.25%", "0.5%"])
def test_the_adaptive_remesh_reports_an_error_no_dense_measurement_exceeds(tmp_path, capsys, pct):
    import json
    from pathlib import Path

    spot = Path(__file__).resolve().parents[2] / "examples" / "spot.obj"
    assert main(["param", str(spot), "-o", str(tmp_path / "s.ply")]) == 0
    assert (
        main(
            [
                "remesh",
                str(spot),
                "--sphere",
                str(tmp_path / "s.ply"),
                "--error",
                pct,
                "-o",
                str(tmp_path / "r.ply"),
                "--report",
                str(tmp_path / "r.json"),
            ]
        )
        == 0
    )
    rep = json.loads((tmp_path / "r.json").read_text())["remesh"]
    src, out = read_mesh(spot), read_mesh(tmp_path / "r.ply")
    dense = max(_dense_max(src, out, 6), _dense_max(out, src, 6))
    assert dense <= rep["hausdorff"]  # the reported distance is an upper bound of measured ones
    assert rep["error_met"] == (rep["hausdorff"] <= rep["error"])
    if rep["error_met"]:
        assert dense <= rep["error"]


def test_a_forged_repair_entry_is_ignored(tmp_path):
    from toolkit.cache import CacheWarning

    ball = shapes.icosphere(2)
    write_mesh(Mesh(ball.vertices, ball.faces[:, ::-1]), str(tmp_path / "e.ply"))  # inward: repair flips it
    (tmp_path / "g.toml").write_text(
        'schema = 1\n[[node]]\nid = "scan"\ntype = "read"\nparams = { path = "e.ply" }\n'
        '[[node]]\nid = "fixed"\ntype = "mesh_repair"\ninputs = ["scan"]\n'
        '[[node]]\nid = "save"\ntype = "write"\ninputs = ["fixed"]\nparams = { path = "r.ply" }\n'
    )
    argv = ["run", str(tmp_path / "g.toml"), "--cache", str(tmp_path / "cache"), "-q", "--force"]
    assert main(argv) == 0
    good = read_mesh(tmp_path / "r.ply")
    _rewrite(_entry(tmp_path / "cache"), _reversed_faces)  # back to inward, "no problems" kept
    with pytest.warns(CacheWarning, match="the report finds no problem, the mesh has faces point inward"):
        assert main(argv) == 0
    np.testing.assert_array_equal(read_mesh(tmp_path / "r.ply").faces, good.faces)


def test_the_geometry_image_size_is_chosen_by_an_error_no_dense_measurement_exceeds(tmp_path):
    import json
    from pathlib import Path

    spot = Path(__file__).resolve().parents[2] / "examples" / "spot.obj"
    assert main(["param", str(spot), "-o", str(tmp_path / "s.ply")]) == 0
    assert (
        main(
            [
                "gim",
                str(spot),
                "--sphere",
                str(tmp_path / "s.ply"),
                "--error",
                "0.5%",
                "-o",
                str(tmp_path / "g.exr"),
                "--report",
                str(tmp_path / "g.json"),
            ]
        )
        == 0
    )
    assert main(["gim-mesh", str(tmp_path / "g.exr"), "-o", str(tmp_path / "m.ply")]) == 0
    rep = json.loads((tmp_path / "g.json").read_text())["geometry_image"]
    src, rebuilt = read_mesh(spot), read_mesh(tmp_path / "m.ply")
    dense = max(_dense_max(src, rebuilt, 6), _dense_max(rebuilt, src, 3))
    assert rep["error_met"] and dense <= rep["error"] <= rep["error_bound"]


def test_inputs_that_differ_only_in_metadata_do_not_share_a_cache_entry(tmp_path):
    # symmetry_split reads the plane from its input's metadata: another plane, another split
    from toolkit import registry
    from toolkit.cache import Cache
    from toolkit.execute import run_filter

    spec = registry.get("symmetry_split")
    e = shapes.ellipsoid((1.0, 0.7, 0.5), 3).replace(vertex_attrs={})
    planes = [
        e.with_attrs(meta={"symmetry_plane": {"point": [0.0, 0.0, 0.0], "normal": n, "asymmetry": 0.0}})
        for n in ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    ]
    fresh = [run_filter(spec, [m], {})[0] for m in planes]
    assert not np.array_equal(fresh[0].vertex_attrs["seam"], fresh[1].vertex_attrs["seam"])  # the premise
    for folder in (None, str(tmp_path / "cache")):
        cache = Cache(folder)
        for m, want in zip(planes, fresh):
            out, rep = run_filter(spec, [m], {}, cache=cache)
            assert not rep.get("cached")
            np.testing.assert_array_equal(out.vertex_attrs["seam"], want.vertex_attrs["seam"])


def test_a_remesh_entry_claiming_a_smaller_error_is_ignored(tmp_path):
    from toolkit.cache import CacheWarning

    write_mesh(shapes.ellipsoid((1.0, 0.7, 0.5), 2), str(tmp_path / "e.ply"))
    (tmp_path / "g.toml").write_text(REMESH_GRAPH.replace("params = { level = 2 }", "params = { level = 2, measure = true }"))
    argv = [
        "run",
        str(tmp_path / "g.toml"),
        "--cache",
        str(tmp_path / "cache"),
        "-q",
        "--force",
        "--report",
        str(tmp_path / "r.json"),
    ]
    assert main(argv) == 0
    import json

    truth = json.loads((tmp_path / "r.json").read_text())["nodes"]["remeshed"]["hausdorff"]

    def smaller(data):
        data["report"]["hausdorff"] = truth / 2

    _rewrite(_entry(tmp_path / "cache"), change_data=smaller)
    with pytest.warns(CacheWarning, match="the report says"):
        assert main(argv) == 0
    assert json.loads((tmp_path / "r.json").read_text())["nodes"]["remeshed"]["hausdorff"] == truth


def test_an_intact_adaptive_remesh_entry_passes_its_checks(tmp_path):
    import warnings

    write_mesh(shapes.ellipsoid((1.0, 0.7, 0.5), 3), str(tmp_path / "e.ply"))
    (tmp_path / "g.toml").write_text(
        REMESH_GRAPH.replace('type = "remesh_uniform"', 'type = "remesh_adaptive"').replace(
            "params = { level = 2 }", 'params = { error = "0.5%" }'
        )
    )
    argv = [
        "run",
        str(tmp_path / "g.toml"),
        "--cache",
        str(tmp_path / "cache"),
        "-q",
        "--force",
        "--report",
        str(tmp_path / "r.json"),
    ]
    assert main(argv) == 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert main(argv) == 0
    import json

    assert json.loads((tmp_path / "r.json").read_text())["nodes"]["remeshed"]["cached"] is True


def test_a_forged_seam_is_ignored(cached):
    from toolkit.cache import CacheWarning

    work, good = cached

    def move_seam(arrays, names):
        seam = arrays[names["seam"]].copy()
        first = int(np.flatnonzero(seam)[0])
        seam[first] = 0  # one vertex off the seam, its faces still in both halves
        arrays[names["seam"]] = seam

    _rewrite(_entry(work / "cache"), move_seam)
    with pytest.warns(CacheWarning, match="1 vertices whose 'seam' or 'half' disagrees"):
        assert main(["run", str(work / "g.toml"), "--cache", str(work / "cache"), "-q"]) == 0
    np.testing.assert_array_equal(read_mesh(work / "s.ply").vertex_attrs["seam"], good.vertex_attrs["seam"])

"""sphere_align, `symsphere align`, `symsphere morph` and symsphere.align on spot against known rotations."""

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import symsphere
from toolkit import registry
from toolkit.app.cli import main
from toolkit.app.inputs import sphere_mesh
from toolkit.io import read_mesh, write_mesh
from toolkit.triangles import flipped_faces
from toolkit.validate import attach_sphere, problems, topology

REPO = Path(__file__).resolve().parents[2]
SPOT = str(REPO / "examples" / "spot.obj")


def angles(a, b):
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1.0, 1.0)))


@pytest.fixture(scope="module")
def spot(tmp_path_factory):
    """Spot, its sphere file, and a file of its sphere under a known random rotation."""
    folder = tmp_path_factory.mktemp("align")
    mesh = symsphere.parameterize(SPOT).mesh
    R0 = Rotation.random(random_state=11).as_matrix()
    rotated = mesh.with_attrs(vertex={"sphere": mesh.vertex_attrs["sphere"] @ R0.T})
    write_mesh(sphere_mesh(mesh), str(folder / "sa.ply"))
    write_mesh(sphere_mesh(rotated), str(folder / "sb.ply"))
    return folder, mesh, rotated


def test_filter_recovers_a_random_rotation(spot):
    _, mesh, rotated = spot
    out, report = registry.get("sphere_align").run(mesh, rotated)
    err = angles(out.vertex_attrs["sphere"], mesh.vertex_attrs["sphere"])
    assert np.median(err) <= 2.0 and np.percentile(err, 95) <= 2.0
    assert report["score"] < 1e-2 and report["score"] <= report["coarse_score"]
    assert np.array_equal(out.vertices, rotated.vertices)  # B's surface and vertex order are kept
    attach_sphere(out, out)  # flip-free, unit, covers the sphere once


def test_cli_align_writes_the_aligned_sphere(spot):
    folder, mesh, _ = spot
    out = folder / "sb_aligned.ply"
    assert (
        main(
            [
                "align",
                SPOT,
                SPOT,
                "--sphere-a",
                str(folder / "sa.ply"),
                "--sphere-b",
                str(folder / "sb.ply"),
                "-o",
                str(out),
                "--rotations",
                "1024",
            ]
        )
        == 0
    )
    aligned = attach_sphere(mesh, read_mesh(str(out)))
    assert np.median(angles(aligned.vertex_attrs["sphere"], mesh.vertex_attrs["sphere"])) <= 2.0


def test_cli_align_refuses_bad_inputs(spot, capsys):
    folder, _, _ = spot
    sb = folder / "sb.ply"
    before = sb.read_bytes()
    assert main(["align", SPOT, SPOT, "--sphere-a", str(folder / "sa.ply"), "--sphere-b", str(sb), "-o", str(sb)]) == 1
    assert "input" in capsys.readouterr().err and sb.read_bytes() == before
    cube = folder / "cube.ply"
    from toolkit.shapes import icosphere

    write_mesh(icosphere(1), str(cube))
    assert (
        main(
            ["align", SPOT, SPOT, "--sphere-a", str(folder / "sa.ply"), "--sphere-b", str(cube), "-o", str(folder / "never.ply")]
        )
        == 1
    )
    assert "vertices" in capsys.readouterr().err and not (folder / "never.ply").exists()


def test_python_align_matches_the_rotation(spot):
    folder, mesh, _ = spot
    m = symsphere.align(SPOT, SPOT, sphere_a=str(folder / "sa.ply"), sphere_b=str(folder / "sb.ply"), rotations=1024)
    assert np.median(angles(m.sphere, mesh.vertex_attrs["sphere"])) <= 2.0
    R = np.asarray(m.report["rotation"])
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-9)


def test_cli_morph_frames_share_faces_and_blend(spot, tmp_path):
    folder, mesh, _ = spot
    # B: spot stretched along x, with A's sphere (the correspondence is the identity).
    stretched = mesh.replace(vertices=mesh.vertices * [1.5, 1.0, 1.0])
    write_mesh(stretched.with_attrs(drop=("sphere",)), str(tmp_path / "b.ply"))
    out = tmp_path / "morph"
    assert (
        main(
            [
                "morph",
                SPOT,
                str(tmp_path / "b.ply"),
                "--sphere-a",
                str(folder / "sa.ply"),
                "--sphere-b",
                str(folder / "sa.ply"),
                "-o",
                str(out),
                "--frames",
                "3",
                "--level",
                "3",
                "--width",
                "96",
                "--height",
                "72",
                "--backend",
                "software",
                "--keep-scale",
            ]
        )
        == 0
    )
    frames = [read_mesh(str(out / f"frame_{k:03d}.ply")) for k in range(3)]
    for f in frames:
        assert np.array_equal(f.faces, frames[0].faces)
        assert problems(topology(f)) == []
    # The middle frame is the average of the ends; the last is the first stretched along x.
    assert np.allclose(frames[1].vertices, 0.5 * (frames[0].vertices + frames[2].vertices))
    assert np.allclose(frames[2].vertices, frames[0].vertices * [1.5, 1.0, 1.0], atol=1e-9)
    from PIL import Image

    with Image.open(out / "morph.gif") as gif:
        assert gif.n_frames == 4 and gif.size == (96, 72)
    assert (out / "strip.png").exists()


def test_cli_morph_matches_b_to_a_scale_by_default(spot, tmp_path):
    folder, mesh, _ = spot
    big = mesh.replace(vertices=mesh.vertices * 4.0 + 10.0)
    write_mesh(big.with_attrs(drop=("sphere",)), str(tmp_path / "big.ply"))
    out = tmp_path / "morph"
    assert (
        main(
            [
                "morph",
                SPOT,
                str(tmp_path / "big.ply"),
                "--sphere-a",
                str(folder / "sa.ply"),
                "--sphere-b",
                str(folder / "sa.ply"),
                "-o",
                str(out),
                "--frames",
                "2",
                "--level",
                "2",
                "--width",
                "64",
                "--height",
                "48",
                "--backend",
                "software",
            ]
        )
        == 0
    )
    first, last = (read_mesh(str(out / f"frame_{k:03d}.ply")) for k in (0, 1))
    # The same shape, moved and scaled: after matching, the two ends coincide.
    assert np.allclose(first.vertices, last.vertices, atol=1e-9)


def test_cli_morph_refuses_bad_frames_and_writes_nothing(spot, tmp_path, capsys):
    folder, _, _ = spot
    out = tmp_path / "never"
    code = main(
        [
            "morph",
            SPOT,
            SPOT,
            "--sphere-a",
            str(folder / "sa.ply"),
            "--sphere-b",
            str(folder / "sa.ply"),
            "-o",
            str(out),
            "--frames",
            "1",
        ]
    )
    assert code in (1, 2) and "--frames" in capsys.readouterr().err and not out.exists()


def test_graph_of_align_remesh_and_blend(tmp_path):
    """param -> sphere_align -> two remeshes -> morph_blend as one graph; spot against itself gives spot's remesh."""
    import shutil

    shutil.copy(SPOT, tmp_path / "spot.obj")
    nodes = [
        ("scan", "read", [], 'path = "spot.obj"'),
        ("param", "spherical_parameterize", ["scan"], ""),
        ("aligned", "sphere_align", ["param", "param"], "rotations = 512"),
        ("ico_a", "remesh_uniform", ["param"], "level = 3"),
        ("ico_b", "remesh_uniform", ["aligned"], "level = 3"),
        ("halfway", "morph_blend", ["ico_a", "ico_b"], ""),
        ("ico_out", "write", ["ico_a"], 'path = "a.ply"'),
        ("out", "write", ["halfway"], 'path = "halfway.ply"'),
    ]
    text = "schema = 1\n" + "".join(
        f'\n[[node]]\nid = "{i}"\ntype = "{t}"\ninputs = {inputs!r}\nparams = {{ {p} }}\n'.replace("'", '"')
        for i, t, inputs, p in nodes
    )
    (tmp_path / "g.toml").write_text(text)
    assert main(["run", str(tmp_path / "g.toml")]) == 0
    a, half = read_mesh(str(tmp_path / "a.ply")), read_mesh(str(tmp_path / "halfway.ply"))
    assert np.array_equal(a.faces, half.faces)
    diag = np.linalg.norm(a.vertices.max(axis=0) - a.vertices.min(axis=0))
    assert np.abs(half.vertices - a.vertices).max() < 1e-4 * diag


def farthest_points(V, k):
    picked = [0]
    d = np.linalg.norm(V - V[0], axis=1)
    for _ in range(k - 1):
        picked.append(int(np.argmax(d)))
        d = np.minimum(d, np.linalg.norm(V - V[picked[-1]], axis=1))
    return np.array(picked)


@pytest.fixture(scope="module")
def six(spot):
    """Six farthest-point vertices of spot, paired with themselves, as a CSV file with a header."""
    folder, mesh, _ = spot
    L = farthest_points(mesh.vertices, 6)
    path = folder / "six.csv"
    path.write_text("a_vertex,b_vertex\n" + "".join(f"{i},{i}\n" for i in L))
    return path, L


def test_no_landmarks_give_exactly_the_rotated_map(spot):
    _, mesh, rotated = spot
    out, report = registry.get("sphere_align").run(mesh, rotated, rotations=512)
    R = np.asarray(report["rotation"])
    expect = rotated.vertex_attrs["sphere"] @ R.T
    expect /= np.linalg.norm(expect, axis=1, keepdims=True)
    assert np.abs(out.vertex_attrs["sphere"] - expect).max() < 1e-14  # the rotation alone, nothing moved after it
    assert report["landmarks"] == 0 and report["landmark_rounds"] == 0
    empty, _ = registry.get("sphere_align").run(mesh, rotated, rotations=512, landmarks="")
    assert np.array_equal(empty.vertex_attrs["sphere"], out.vertex_attrs["sphere"])


def test_landmarks_on_a_rotated_copy_recover_the_map(spot, six):
    """B = A with its sphere rotated, landmarks i <-> i: A's map at the landmarks, and everywhere else."""
    _, mesh, rotated = spot
    path, L = six
    out, report = registry.get("sphere_align").run(mesh, rotated, rotations=512, landmarks=str(path))
    S, SA = out.vertex_attrs["sphere"], mesh.vertex_attrs["sphere"]
    assert np.linalg.norm(S[L] - SA[L], axis=1).max() <= 1e-9
    assert report["landmarks"] == 6 and report["landmark_residual"] <= 1e-9
    assert angles(S, SA).max() < 0.01
    attach_sphere(out, out)  # flip-free, unit, covers the sphere once


def test_landmarks_undo_part_of_a_smooth_warp(spot, six):
    """B's sphere twisted about an axis, then rotated: the landmarks land on A's points, nothing
    flips, and the map as a whole comes closer to A's than the best rotation alone brings it."""
    _, mesh, _ = spot
    path, L = six
    SA = mesh.vertex_attrs["sphere"]
    twisted = Rotation.from_rotvec(np.outer(0.3 * SA[:, 2], [0.0, 0.0, 1.0])).apply(np.array(SA))
    R0 = Rotation.random(random_state=4).as_matrix()
    b = mesh.with_attrs(vertex={"sphere": twisted @ R0.T})
    plain, _ = registry.get("sphere_align").run(mesh, b, rotations=512)
    out, report = registry.get("sphere_align").run(mesh, b, rotations=512, landmarks=str(path))
    S = out.vertex_attrs["sphere"]
    assert np.linalg.norm(S[L] - SA[L], axis=1).max() <= 1e-9
    assert not flipped_faces(S, mesh.faces).any()
    assert np.median(angles(S, SA)) < 0.9 * np.median(angles(plain.vertex_attrs["sphere"], SA))
    assert report["landmark_arc_degrees"] > 1.0


def test_cli_and_python_align_with_landmarks(spot, six, tmp_path):
    folder, mesh, _ = spot
    path, L = six
    out = tmp_path / "aligned.ply"
    args = ["align", SPOT, SPOT, "--sphere-a", str(folder / "sa.ply"), "--sphere-b", str(folder / "sb.ply")]
    assert main(args + ["-o", str(out), "--rotations", "512", "--landmarks", str(path)]) == 0
    S = attach_sphere(mesh, read_mesh(str(out))).vertex_attrs["sphere"]
    assert np.linalg.norm(S[L] - mesh.vertex_attrs["sphere"][L], axis=1).max() <= 1e-9
    m = symsphere.align(
        SPOT, SPOT, sphere_a=str(folder / "sa.ply"), sphere_b=str(folder / "sb.ply"), rotations=512, landmarks=path
    )
    assert np.linalg.norm(m.sphere[L] - mesh.vertex_attrs["sphere"][L], axis=1).max() <= 1e-9
    assert m.report["landmarks"] == 6
    with pytest.raises(symsphere.SymsphereError, match="path of a CSV file"):
        symsphere.align(SPOT, SPOT, sphere_a=str(folder / "sa.ply"), sphere_b=str(folder / "sb.ply"), landmarks=[(0, 0)])


@pytest.mark.parametrize(
    "text, message",
    [
        (
            "a,b\n0,0\n5000,3\n",
            "1 of 2 landmark pairs have a vertex index out of range (A has 2930 vertices, B 2930); first: line 3",
        ),
        ("0,0\n1.5,2\n", "line 2: '1.5,2' is not two vertex indices"),
        ("0,1\n3,1\n", "B vertex 1 is in 2 pairs (two landmarks on one vertex): line 1 and line 2"),
        ("0,1\n0,2\n", "A vertex 0 is in 2 pairs (two landmarks on one vertex)"),
        ("0,1\n0,1\n", "(the same pair twice)"),
    ],
)
def test_cli_align_refuses_bad_landmarks_and_writes_nothing(spot, tmp_path, capsys, text, message):
    folder, _, _ = spot
    pairs = tmp_path / "pairs.csv"
    pairs.write_text(text)
    out = tmp_path / "never.ply"
    args = ["align", SPOT, SPOT, "--sphere-a", str(folder / "sa.ply"), "--sphere-b", str(folder / "sb.ply")]
    assert main(args + ["-o", str(out), "--rotations", "64", "--landmarks", str(pairs)]) == 1
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not out.exists() and pairs.read_text() == text
    # the landmark file is an input: never written over
    assert main(args + ["-o", str(pairs), "--rotations", "64", "--landmarks", str(pairs), "--force"]) == 1
    assert pairs.read_text() == text


def test_cli_align_names_the_pair_that_cannot_reach_its_target(spot, tmp_path, capsys):
    """Two neighbours of B asked to trade places: no flip-free map of this triangulation does it."""
    folder, mesh, _ = spot
    u, v = (int(i) for i in mesh.faces[0, :2])
    pairs = tmp_path / "swap.csv"
    pairs.write_text(f"{v},{u}\n{u},{v}\n")
    out = tmp_path / "never.ply"
    args = ["align", SPOT, SPOT, "--sphere-a", str(folder / "sa.ply"), "--sphere-b", str(folder / "sb.ply")]
    assert main(args + ["-o", str(out), "--rotations", "256", "--landmarks", str(pairs)]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "cannot come closer to its target without flipping a face" in err
    assert f"(A vertex {v}, B vertex {u})" in err or f"(A vertex {u}, B vertex {v})" in err
    assert not out.exists()

"""symsphere view: a headless screenshot with something drawn, and one-line errors for bad inputs."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from toolkit.app.cli import main
from toolkit.app.view import corner_sphere_coords, front_camera, layout_offsets, view
from toolkit.errors import MissingDependencyError
from toolkit.io import write_mesh
from toolkit.pictures import read_png
from toolkit.shapes import ellipsoid, icosphere, torus

REPO = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def meshes(tmp_path_factory):
    d = tmp_path_factory.mktemp("view")
    m = ellipsoid((1.0, 0.7, 0.5), 2)
    half = (np.asarray(m.vertices)[m.faces].mean(axis=1)[:, 1] < 0).astype(np.int8)
    write_mesh(m.replace(vertex_attrs={}), str(d / "ell.ply"))
    write_mesh(m.with_attrs(face={"half": half}), str(d / "ell_sphere.ply"))
    write_mesh(icosphere(1), str(d / "ico.ply"))
    write_mesh(torus(), str(d / "torus.ply"))
    write_mesh(icosphere(2), str(d / "remesh.ply"))
    other = m.replace(faces=np.ascontiguousarray(np.asarray(m.faces)[::-1]))  # same counts, faces in another order
    write_mesh(other, str(d / "reordered_sphere.ply"))
    return d


def _drawn_fraction(path):
    img = read_png(str(path)).astype(np.int64)
    background = img[0, 0]
    return float((np.abs(img - background).sum(axis=2) > 30).mean())


def test_screenshot_cli_draws_the_model_and_sphere(meshes, tmp_path):
    pytest.importorskip("polyscope")
    work = tmp_path / "work"
    work.mkdir()
    out = work / "shot.png"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    # Its own process: polyscope initialises once per process.
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "toolkit.app.cli",
            "view",
            str(meshes / "ell.ply"),
            "--sphere",
            str(meshes / "ell_sphere.ply"),
            "--remesh",
            str(meshes / "remesh.ply"),
            "--screenshot",
            str(out),
            "--width",
            "320",
            "--height",
            "160",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=work,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr
    assert [p.name for p in work.iterdir()] == ["shot.png"]  # no imgui.ini / .polyscope.ini left behind
    img = read_png(str(out))
    assert img.shape == (160, 320, 3)
    assert _drawn_fraction(out) > 0.05
    assert "model, sphere, remesh" in proc.stdout


def test_screenshot_with_the_pictures_fallback(meshes, tmp_path):
    out = tmp_path / "p.png"
    info = view(
        str(meshes / "ell.ply"),
        str(meshes / "ell_sphere.ply"),
        screenshot=str(out),
        backend="pictures",
        show="halves",
        width=200,
        height=100,
    )
    assert info["backend"] == "toolkit.pictures" and info["structures"] == ["model", "sphere"]
    assert read_png(str(out)).shape == (100, 200, 3) and _drawn_fraction(out) > 0.05


@pytest.mark.parametrize(
    "args, needle",
    [
        (["torus.ply"], "MeshValidationError: torus.ply: input 'mesh': not genus 0"),  # param's words
        (["torus.ply", "--sphere", "ico.ply"], "MeshValidationError: torus.ply: not genus 0"),  # remesh's
        (["ell.ply", "--sphere", "ico.ply"], "MeshValidationError: ico.ply: 42 vertices and 80 faces"),
        (["ell.ply", "--sphere", "reordered_sphere.ply"], "MeshValidationError: reordered_sphere.ply: 320 faces differ"),
    ],
)
def test_bad_inputs_are_one_line_exit_1(meshes, tmp_path, capsys, args, needle):
    out = tmp_path / "x.png"
    argv = [
        "view",
        *[str(meshes / a) if a.endswith(".ply") else a for a in args],
        "--screenshot",
        str(out),
        "--backend",
        "pictures",
    ]
    assert main(argv) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(needle), err
    assert not out.exists()


def test_missing_polyscope_says_how_to_install(meshes, monkeypatch):
    monkeypatch.setitem(sys.modules, "polyscope", None)  # import polyscope -> ImportError
    with pytest.raises(MissingDependencyError, match=r'pip install "symsphere\[view\]"'):
        view(str(meshes / "ell.ply"), str(meshes / "ell_sphere.ply"))


def test_corner_coords_unwrap_across_the_meridian():
    # One face straddling phi = 0 (from +z toward +x): its phi values stay within one cell span.
    sphere = np.array([[0.1, 0.0, 1.0], [-0.1, 0.0, 1.0], [0.0, 0.1, 1.0]])
    sphere /= np.linalg.norm(sphere, axis=1, keepdims=True)
    uv = corner_sphere_coords(sphere, np.array([[0, 1, 2]]), count=8)
    assert np.ptp(uv[:, 0]) < 1.0 and np.ptp(uv[:, 1]) < 1.0


def test_layout_and_camera():
    assert layout_offsets([np.array([2.0, 1, 1]), np.array([1.0, 1, 1])], 0.5) == [0.0, 2.0]
    eye, target = front_camera(np.array([-4.0, -1, -1]), np.array([4.0, 1, 1]), aspect=2.0)
    assert np.allclose(target, 0) and eye[2] > 4.0


def test_window_without_a_display_is_one_line(meshes, monkeypatch, capsys):
    pytest.importorskip("polyscope")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    assert main(["view", str(meshes / "ell.ply"), "--sphere", str(meshes / "ell_sphere.ply")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no display" in err[0] and "--screenshot" in err[0]


def _loop_quantities(model):
    """Per-vertex area share and mean corner-angle error, recomputed face by face (arccos of dot products)."""
    v, s, faces = np.asarray(model.vertices), np.asarray(model.vertex_attrs["sphere"]), np.asarray(model.faces)
    n = len(v)
    share, share_s, error_sum, count = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    for f in faces:
        for pts, acc in ((v, share), (s, share_s)):
            a, b, c = pts[f]
            acc[f] += 0.5 * np.linalg.norm(np.cross(b - a, c - a)) / 3.0
        for k in range(3):
            angles = []
            for pts in (v, s):
                p, q, r = pts[f[k]], pts[f[(k + 1) % 3]], pts[f[(k + 2) % 3]]
                u, w = q - p, r - p
                angles.append(np.arccos(np.clip(u @ w / np.linalg.norm(u) / np.linalg.norm(w), -1, 1)))
            error_sum[f[k]] += np.degrees(abs(angles[0] - angles[1]))
            count[f[k]] += 1
    return np.log2((share_s / share_s.sum()) / (share / share.sum())), error_sum / count


def test_distortion_is_per_vertex_and_recomputes_face_by_face():
    from toolkit.app.view import distortion_quantities

    m = ellipsoid((1.0, 0.6, 0.4), 2)
    v = np.asarray(m.vertices)
    model = m.with_attrs(vertex={"sphere": v / np.linalg.norm(v, axis=1, keepdims=True)})
    q = distortion_quantities(model)
    assert q["area"].shape == q["angle"].shape == (m.n_vertices,) and q["angle_corners"].shape == (3 * m.n_faces,)
    area, angle = _loop_quantities(model)
    assert np.allclose(q["area"], area, atol=1e-9) and np.allclose(q["angle"], angle, atol=1e-6)
    assert np.ptp(q["area"]) > 0.5 and q["angle"].max() > 5  # a squashed ellipsoid is distorted on its sphere
    same = distortion_quantities(model.replace(vertices=3.0 * v))  # relative areas: the scale does not matter
    assert np.allclose(same["area"], q["area"]) and np.allclose(same["angle"], q["angle"])
    ico = icosphere(2)
    exact = distortion_quantities(ico.with_attrs(vertex={"sphere": ico.vertices}))  # the sphere is its own map
    assert np.allclose(exact["area"], 0, atol=1e-12) and np.allclose(exact["angle_corners"], 0, atol=1e-9)


def test_screenshots_of_area_and_angle_draw_with_polyscope(meshes, tmp_path):
    pytest.importorskip("polyscope")
    code = (
        "import sys; from toolkit.app.view import view\n"
        "for show in ('area', 'angle'):\n"
        "    info = view(sys.argv[1], sys.argv[2], screenshot=f'{sys.argv[3]}/{show}.png', show=show, width=320,\n"
        "                height=160, backend='polyscope')\n"
        "    print(show, info['backend'])\n"
    )
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run(
        [sys.executable, "-c", code, str(meshes / "ell.ply"), str(meshes / "ell_sphere.ply"), str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr
    ours = [line for line in proc.stdout.splitlines() if not line.startswith("[polyscope]")]
    assert ours == ["area polyscope (openGL3_egl)", "angle polyscope (openGL3_egl)"]
    for show in ("area", "angle"):
        img = read_png(str(tmp_path / f"{show}.png"))
        assert img.shape == (160, 320, 3) and _drawn_fraction(tmp_path / f"{show}.png") > 0.05

"""toolkit.app.report and the render/report CLI commands: a real report folder whose every <img> resolves."""

import os
import shutil
import subprocess
from html.parser import HTMLParser

import numpy as np
import pytest

from toolkit.app.cli import main
from toolkit.app.report import build_html, make_report
from toolkit.errors import MeshIOError, MeshValidationError
from toolkit.io import read_mesh, write_mesh
from toolkit.pictures import read_png
from toolkit.shapes import ellipsoid, icosphere


class Images(HTMLParser):
    def __init__(self):
        super().__init__()
        self.srcs, self.links, self.text = [], [], []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.srcs.append(a.get("src"))
        if tag == "a":
            self.links.append(a.get("href"))

    def handle_data(self, data):
        self.text.append(data)


@pytest.fixture(scope="module")
def meshes(tmp_path_factory):
    d = tmp_path_factory.mktemp("in")
    m = ellipsoid((1.0, 0.7, 0.5), 2)
    half = (np.asarray(m.vertices)[m.faces].mean(axis=1)[:, 1] < 0).astype(np.int8)
    write_mesh(m.replace(vertex_attrs={}), str(d / "ell.ply"))
    write_mesh(m.with_attrs(face={"half": half}), str(d / "ell_sphere.ply"))
    return d


@pytest.fixture(scope="module")
def report_dir(meshes, tmp_path_factory):
    out = tmp_path_factory.mktemp("out") / "rep"
    result = make_report(str(meshes / "ell.ply"), str(out), sphere_path=str(meshes / "ell_sphere.ply"),
                         width=160, height=120, remesh_level=1)
    return out, result


def test_report_html_references_every_picture(report_dir):
    out, result = report_dir
    p = Images()
    p.feed((out / "report.html").read_text(encoding="utf-8"))
    assert len(p.srcs) >= 6
    for src in p.srcs:
        assert not src.startswith(("http:", "https:", "/")), src  # self-contained, relative
        img = read_png(str(out / src))
        assert img.ndim == 3 and img.shape[2] == 3 and img.size > 0
    for href in p.links:
        assert (out / href).is_file(), href
    text = " ".join(p.text)
    for needle in ("flipped faces", "angle distortion", "L2 stretch", "seconds", "Parameters"):
        assert needle in text
    names = set(os.listdir(out))
    assert {"report.html", "ell_sphere.ply", "seam.png", "chessboard_all.png"} <= names
    assert not [n for n in os.listdir(out.parent) if n.startswith(".")]  # the temp folder is gone
    assert result["frames"] >= 6 and result["seconds_per_frame"] > 0


def test_report_outputs_are_readable(report_dir):
    out, _ = report_dir
    m = read_mesh(str(out / "ell_sphere.ply"))
    assert "sphere" in m.vertex_attrs
    if (out / "ell_remesh1.ply").exists():
        assert read_mesh(str(out / "ell_remesh1.ply")).n_faces == 80


def test_report_measures_of_the_exact_parameterization(report_dir):
    _, result = report_dir
    m = result["measures"]
    assert m["flips"] == 0 and abs(m["solid_angle_ratio"] - 1) < 1e-6


def test_existing_folder_needs_force_and_is_replaced_whole(meshes, tmp_path):
    out = tmp_path / "rep"
    out.mkdir()
    (out / "old.txt").write_text("x")
    args = dict(sphere_path=str(meshes / "ell_sphere.ply"), width=64, height=48, remesh_level=0,
                geometry_image=False)
    with pytest.raises(MeshIOError, match="exists"):
        make_report(str(meshes / "ell.ply"), str(out), **args)
    assert (out / "old.txt").exists()
    make_report(str(meshes / "ell.ply"), str(out), force=True, embed=True, **args)
    assert not (out / "old.txt").exists() and (out / "report.html").exists()
    p = Images()
    p.feed((out / "report.html").read_text(encoding="utf-8"))
    assert p.srcs and all(s.startswith("data:image/png;base64,") for s in p.srcs)
    assert sorted(os.listdir(tmp_path)) == ["rep"]


def test_failed_run_leaves_nothing(meshes, tmp_path):
    bad = tmp_path / "other.ply"
    write_mesh(icosphere(1), str(bad))
    with pytest.raises(MeshValidationError, match="vertices"):
        make_report(str(meshes / "ell.ply"), str(tmp_path / "rep"), sphere_path=str(bad))
    assert sorted(os.listdir(tmp_path)) == ["other.ply"]


def test_build_html_escapes_and_embeds():
    page = build_html(title="a <b>", summary={"k": "<x>"}, measures=None, stages=[("s", 0.5)],
                      images=[("cap", b"\x89PNG...")], params={"p": {"x": 1}})
    assert "&lt;b&gt;" in page and "<x>" not in page
    p = Images()
    p.feed(page)
    assert p.srcs == ["data:image/png;base64," + __import__("base64").b64encode(b"\x89PNG...").decode()]


def test_cli_render_and_errors(meshes, tmp_path, capsys):
    out = tmp_path / "a.png"
    rc = main(["render", str(meshes / "ell.ply"), "--sphere", str(meshes / "ell_sphere.ply"), "--kind", "seam",
               "-o", str(out), "--width", "96", "--height", "64"])
    assert rc == 0 and read_png(str(out)).shape == (64, 96, 3)
    bad = tmp_path / "ico.ply"
    write_mesh(icosphere(1), str(bad))
    rc = main(["render", str(meshes / "ell.ply"), "--sphere", str(bad), "--kind", "area", "-o",
               str(tmp_path / "b.png")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1 and err[0].startswith("MeshValidationError") and "42 vertices" in err[0]
    assert not (tmp_path / "b.png").exists()


def test_cli_report(meshes, tmp_path):
    rc = main(["report", str(meshes / "ell.ply"), "--sphere", str(meshes / "ell_sphere.ply"), "-o",
               str(tmp_path / "r"), "--level", "0", "--no-geometry-image", "--width", "64", "--height", "48", "-q"])
    assert rc == 0 and (tmp_path / "r" / "report.html").exists()


def test_screenshot_with_chromium(report_dir, tmp_path):
    exe = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
    if not exe:
        pytest.skip("no chromium on PATH")
    out, _ = report_dir
    shot = tmp_path / "shot.png"
    subprocess.run([exe, "--headless", "--no-sandbox", "--disable-gpu", f"--screenshot={shot}",
                    "--window-size=1000,1400", (out / "report.html").as_uri()], check=True, timeout=60,
                   capture_output=True)
    assert shot.stat().st_size > 10_000


def test_report_times_the_parameterization_stages(meshes, tmp_path):
    # The parameterization run by the report lists its own stages (indented) under its total.
    result = make_report(str(meshes / "ell.ply"), str(tmp_path / "rep"), width=64, height=48, remesh_level=0,
                         geometry_image=False)
    stages = dict(result["stages"])
    subs = {k.split(" / ")[1]: v for k, v in stages.items() if k.startswith("  spherical_parameterize / ")}
    assert {"symmetry_plane", "hemisphere_map"} <= set(subs)
    assert 0 < sum(subs.values()) <= stages["spherical_parameterize"]
    page = (tmp_path / "rep" / "report.html").read_text()
    assert "spherical_parameterize / hemisphere_map" in page
    total = sum(v for k, v in result["stages"] if not k.startswith(" "))
    assert f"{total:.3f}" in page  # the page's total counts each second once

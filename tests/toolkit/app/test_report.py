"""toolkit.app.report and the render/report CLI commands: a real report folder whose every <img> resolves."""

import base64
import html
import json
import os
import select
import shutil
import subprocess
import time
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
    result = make_report(
        str(meshes / "ell.ply"),
        str(out),
        sphere_path=str(meshes / "ell_sphere.ply"),
        width=160,
        height=120,
        remesh_level=1,
        sweep=(0.0, 1.0),
    )
    return out, result


REPORT_ARGS = dict(width=64, height=48, remesh_level=1, geometry_image=False)


@pytest.fixture(scope="module")
def computed(meshes, tmp_path_factory):
    """A report that parameterizes the mesh itself."""
    out = tmp_path_factory.mktemp("computed") / "rep"
    return out, make_report(str(meshes / "ell.ply"), str(out), **REPORT_ARGS)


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


def test_a_computed_report_samples_the_map_made_for_sampling_and_says_so(computed):
    out, _ = computed
    text = (out / "report.html").read_text(encoding="utf-8")
    assert "made for sampling" in text and "the default map (`symsphere param`) has angle" in text
    graph = (out / "report.toml").read_text(encoding="utf-8")
    assert 'purpose = "sampling"' in graph


def test_report_histograms_and_balance_sweep(report_dir):
    out, result = report_dir
    page = (out / "report.html").read_text(encoding="utf-8")
    for name in ("area_histogram.png", "angle_histogram.png", "balance_sweep.png"):
        img = read_png(str(out / name))
        assert img.shape[0] >= 200 and img.shape[1] >= 320 and (img < 250).any(), name  # something drawn
        assert f'src="{name}"' in page
    assert [r["balance"] for r in result["sweep"]] == [0.0, 1.0]
    assert all(r["flips"] == 0 and r["angle_deg"] >= 0 and r["area"] >= 0 for r in result["sweep"])


def test_cli_report_rejects_a_bad_sweep_before_writing(meshes, tmp_path, capsys):
    rc = main(["report", str(meshes / "ell.ply"), "-o", str(tmp_path / "r"), "--sweep", "0,2"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1 and "--sweep 0,2" in err[0]
    assert not (tmp_path / "r").exists()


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


def test_existing_folder_needs_force_and_only_a_written_one_is_replaced_whole(meshes, tmp_path):
    out = tmp_path / "rep"
    out.mkdir()
    (out / "old.txt").write_text("x")
    args = dict(sphere_path=str(meshes / "ell_sphere.ply"), width=64, height=48, remesh_level=0, geometry_image=False)
    with pytest.raises(MeshIOError, match="exists"):
        make_report(str(meshes / "ell.ply"), str(out), **args)
    with pytest.raises(MeshIOError, match="holds files symsphere did not write"):
        make_report(str(meshes / "ell.ply"), str(out), force=True, **args)
    assert sorted(os.listdir(out)) == ["old.txt"] and sorted(os.listdir(tmp_path)) == ["rep"]
    (out / "old.txt").unlink()
    out.rmdir()
    make_report(str(meshes / "ell.ply"), str(out), **args)
    first = set(os.listdir(out))
    make_report(str(meshes / "ell.ply"), str(out), force=True, embed=True, **args)  # what it wrote: replaced
    assert set(os.listdir(out)) == first and (out / "report.html").exists()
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
    page = build_html(
        title="a <b>",
        summary={"k": "<x>"},
        measures=None,
        stages=[("s", 0.5)],
        images=[("cap", b"\x89PNG...")],
        params={"p": {"x": 1}},
    )
    assert "&lt;b&gt;" in page and "<x>" not in page
    p = Images()
    p.feed(page)
    assert p.srcs == ["data:image/png;base64," + __import__("base64").b64encode(b"\x89PNG...").decode()]


def test_cli_render_and_errors(meshes, tmp_path, capsys):
    out = tmp_path / "a.png"
    rc = main(
        [
            "render",
            str(meshes / "ell.ply"),
            "--sphere",
            str(meshes / "ell_sphere.ply"),
            "--kind",
            "seam",
            "-o",
            str(out),
            "--width",
            "96",
            "--height",
            "64",
        ]
    )
    assert rc == 0 and read_png(str(out)).shape == (64, 96, 3)
    bad = tmp_path / "ico.ply"
    write_mesh(icosphere(1), str(bad))
    rc = main(["render", str(meshes / "ell.ply"), "--sphere", str(bad), "--kind", "area", "-o", str(tmp_path / "b.png")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1 and err[0].startswith("MeshValidationError") and "42 vertices" in err[0]
    assert not (tmp_path / "b.png").exists()


def test_cli_report(meshes, tmp_path):
    rc = main(
        [
            "report",
            str(meshes / "ell.ply"),
            "--sphere",
            str(meshes / "ell_sphere.ply"),
            "-o",
            str(tmp_path / "r"),
            "--level",
            "0",
            "--no-geometry-image",
            "--width",
            "64",
            "--height",
            "48",
            "-q",
        ]
    )
    assert rc == 0 and (tmp_path / "r" / "report.html").exists()


def _chromium():
    return shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")


class Chromium:
    """Headless Chromium driven over the DevTools protocol on a pipe (``--remote-debugging-pipe``).

    No websocket library: the browser reads NUL-terminated JSON commands on fd 3 and answers on
    fd 4. :meth:`load` navigates, waits for the load event and returns what the page saw:
    every ``<img>`` as (src, complete, naturalWidth, naturalHeight) and the console / log errors.
    """

    def __init__(self, exe, width=1000, height=1400, timeout=60.0):
        r_in, self._w = os.pipe()
        self._r, w_out = os.pipe()

        def child_fds():
            a, b = os.dup(r_in), os.dup(w_out)  # first above 4, so the dup2 calls cannot clobber each other
            os.dup2(a, 3)
            os.dup2(b, 4)

        self.proc = subprocess.Popen(
            [
                exe,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--no-first-run",
                "--remote-debugging-pipe",
                f"--window-size={width},{height}",
                "about:blank",
            ],
            preexec_fn=child_fds,
            pass_fds=(3, 4),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        os.close(r_in)
        os.close(w_out)
        self.timeout, self.events, self._buf, self._n = timeout, [], b"", 0
        page = next(t for t in self.send("Target.getTargets")["targetInfos"] if t["type"] == "page")
        self.session = self.send("Target.attachToTarget", {"targetId": page["targetId"], "flatten": True})["sessionId"]
        for domain in ("Page", "Runtime", "Log"):
            self.send(f"{domain}.enable", session=self.session)

    def send(self, method, params=None, session=None):
        self._n += 1
        msg = {"id": self._n, "method": method, "params": params or {}, **({"sessionId": session} if session else {})}
        os.write(self._w, json.dumps(msg).encode() + b"\0")
        return self._wait(lambda m, n=self._n: m.get("id") == n)

    def _wait(self, wanted):
        end = time.monotonic() + self.timeout
        while True:
            while b"\0" in self._buf:
                raw, self._buf = self._buf.split(b"\0", 1)
                msg = json.loads(raw)
                if "method" in msg:
                    self.events.append(msg)
                if wanted(msg):
                    if "error" in msg:
                        raise RuntimeError(f"chromium: {msg['error']}")
                    return msg.get("result", msg.get("params"))
            left = end - time.monotonic()
            if left <= 0 or not select.select([self._r], [], [], left)[0]:
                raise TimeoutError("chromium did not answer in time")
            chunk = os.read(self._r, 1 << 20)
            if not chunk:
                raise EOFError("chromium closed its DevTools pipe")
            self._buf += chunk

    def load(self, url):
        self.events.clear()
        self.send("Page.navigate", {"url": url}, session=self.session)
        self._wait(lambda m: m.get("method") == "Page.loadEventFired")
        js = (
            "JSON.stringify([...document.images].map(i => [i.getAttribute('src').slice(0, 60), i.complete, "
            "i.naturalWidth, i.naturalHeight]))"
        )
        images = json.loads(
            self.send("Runtime.evaluate", {"expression": js, "returnByValue": True}, session=self.session)["result"]["value"]
        )
        errors = []
        for e in self.events:
            p = e["params"]
            if e["method"] == "Runtime.consoleAPICalled" and p["type"] in ("error", "assert"):
                errors.append(" ".join(str(a.get("value", a.get("description", ""))) for a in p["args"]))
            elif e["method"] == "Runtime.exceptionThrown":
                errors.append(p["exceptionDetails"].get("text", "exception"))
            elif e["method"] == "Log.entryAdded" and p["entry"]["level"] == "error":
                errors.append(f"{p['entry']['text']} {p['entry'].get('url', '')}")
        return images, errors

    def screenshot(self, path):
        shot = self.send("Page.captureScreenshot", {"format": "png", "captureBeyondViewport": True}, session=self.session)
        path.write_bytes(base64.b64decode(shot["data"]))

    def close(self):
        try:
            self.send("Browser.close")
        except (OSError, EOFError, TimeoutError, RuntimeError):
            pass
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        os.close(self._w)
        os.close(self._r)


@pytest.fixture(scope="module")
def chromium():
    exe = _chromium()
    if not exe:  # .ci/run installs Debian's chromium; elsewhere: apt-get install -y chromium
        pytest.skip("no chromium on PATH")
    browser = Chromium(exe)
    yield browser
    browser.close()


def test_report_in_a_real_browser(report_dir, chromium, tmp_path):
    out, _ = report_dir
    images, errors = chromium.load((out / "report.html").as_uri())
    assert len(images) >= 6
    for src, complete, w, h in images:
        assert complete and w > 0 and h > 0, f"{src} did not decode ({w}x{h})"
    assert errors == []
    shot = tmp_path / "report.png"
    chromium.screenshot(shot)
    img = read_png(str(shot))
    assert img.shape[1] > 900 and img.shape[0] >= 1000 and img.std() > 10  # more than a blank page


def test_the_browser_check_sees_broken_pages(report_dir, chromium, tmp_path):
    # The check above would fail on a missing picture or a console error.
    out, _ = report_dir
    page = (
        (out / "report.html")
        .read_text(encoding="utf-8")
        .replace("</body>", '<img src="missing.png"><script>console.error("boom")</script></body>')
    )
    broken = out.parent / "broken.html"
    broken.write_text(page, encoding="utf-8")
    try:
        images, errors = chromium.load(broken.as_uri())
    finally:
        broken.unlink()
    assert [w for src, _, w, _ in images if src == "missing.png"] == [0]
    assert any("boom" in e for e in errors) and any("missing.png" in e for e in errors)


def test_report_times_the_parameterization_stages(meshes, tmp_path):
    # The parameterization run by the report lists its own stages (indented) under its total.
    result = make_report(
        str(meshes / "ell.ply"), str(tmp_path / "rep"), width=64, height=48, remesh_level=0, geometry_image=False
    )
    stages = dict(result["stages"])
    subs = {k.split(" / ")[1]: v for k, v in stages.items() if k.startswith("  spherical_parameterize / ")}
    assert {"symmetry_plane", "hemisphere_map"} <= set(subs)
    assert 0 < sum(subs.values()) <= stages["spherical_parameterize"]
    page = (tmp_path / "rep" / "report.html").read_text()
    assert "spherical_parameterize / hemisphere_map" in page
    total = sum(v for k, v in result["stages"] if not k.startswith(" "))
    assert f"{total:.3f}" in page  # the page's total counts each second once


def _outputs(folder):
    """The files of a report folder that a graph node or the report wrote (all but the page, charts and graph)."""
    own = {
        "report.html",
        "report.toml",
        ".symsphere-files.json",
        "area_histogram.png",
        "angle_histogram.png",
        "balance_sweep.png",
        "gim_normals.png",
    }
    return sorted(n for n in os.listdir(folder) if n not in own and not n.endswith(".provenance.json"))


def test_a_provenance_file_beside_every_output(report_dir, computed):
    for out in (report_dir[0], computed[0]):
        outputs = _outputs(out)
        assert {"ell_sphere.ply", "ell_remesh1.ply", "seam.png", "chessboard_all.png"} <= set(outputs)
        for name in outputs:
            prov = json.loads((out / f"{name}.provenance.json").read_text())
            assert prov["output"] == str(out / name)  # where the file is now, not the temporary folder
            assert all(not isinstance(v, str) or ".tmp." not in v for v in prov.get("resolved", {}).values())
    prov = json.loads((computed[0] / "ell_sphere.ply.provenance.json").read_text())
    assert prov["node"] == "save_sphere" and prov["type"] == "write@1" and len(prov["input_fingerprints"]) == 1
    assert prov["graph_file"] == str(computed[0] / "report.toml") and (computed[0] / "report.toml").is_file()


def test_report_html_shows_the_composites_own_parameters(computed):
    page = (computed[0] / "report.html").read_text(encoding="utf-8")
    params = page[page.index("<h2>Parameters") :]
    row = params[params.index("<td>spherical_parameterize</td>") :].split("</tr>")[0]
    shown = json.loads(html.unescape(row.split("<code>")[1].split("</code>")[0]))
    from filters.spherical_parameterize import relax_weight

    assert shown["relax_weight"] == relax_weight(shown["balance"]) and shown["refine"]["iterations"] >= 1
    assert shown["relax_iterations"] == 50  # the run's parameters as written are there too


def test_a_second_report_with_the_cache_reuses_the_parameterization(computed, meshes, tmp_path):
    cache = str(tmp_path / "cache")
    first = make_report(str(meshes / "ell.ply"), str(tmp_path / "first"), cache=cache, **REPORT_ARGS)
    second = make_report(str(meshes / "ell.ply"), str(tmp_path / "second"), cache=cache, **REPORT_ARGS)
    assert first["cached"] == [] and "sphere" in second["cached"]
    sphere = (computed[0] / "ell_sphere.ply").read_bytes()  # the same sphere with or without the cache
    assert (tmp_path / "first" / "ell_sphere.ply").read_bytes() == sphere
    assert (tmp_path / "second" / "ell_sphere.ply").read_bytes() == sphere
    assert "spherical_parameterize (cached)" in dict(second["stages"])
    rc = main(
        [
            "report",
            str(meshes / "ell.ply"),
            "-o",
            str(tmp_path / "cli"),
            "--level",
            "1",
            "--no-geometry-image",
            "--width",
            "64",
            "--height",
            "48",
            "-q",
            "--cache",
            cache,
        ]
    )
    assert rc == 0 and (tmp_path / "cli" / "ell_sphere.ply").read_bytes() == sphere

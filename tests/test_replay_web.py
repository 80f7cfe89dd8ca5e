"""python -m hzd_mj.replay: the web viewer's camera and state stream (seen in headless Chromium),
the plain-text URL in a log, and the message for a folder that is not a run folder."""

from __future__ import annotations

import base64
import contextlib
import io
import itertools
import json
import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from hzd_mj.errors import SpecError
from hzd_mj.product.report import compare, replay

ROOT = Path(__file__).resolve().parents[1]
RECORDED = ROOT / "tests" / "recorded"

SATURATION = 80
"""A screenshot pixel whose largest and smallest colour channels [0-255] differ by more than this
is one of the biped's legs (red 0.85 0.35 0.25, blue 0.25 0.45 0.85: 153); the floor, the sky and
the dark torso stay under 50."""
BIPED_PIXELS = 1000
"""Leg pixels a 1280x577 view of the whole biped holds at the viewer's distance (about 2700
measured); the edge of one leg, as seen at the edge of the view, is under 600."""
SHOTS = 5
"""Screenshots looked at once the biped is seen (each takes 1 to 10 s here: Chromium renders WebGL on the CPU)."""
LOOP_S = 14.2 / 4
"""One loop of the replayed walk at --speed 4 [s] (the optimized gait's 20 footstrikes, 14.2 s simulated)."""
STATUS_BAR_PX = 40
"""The Studio status bar at the bottom of the page (its green 'Controlling' dot is saturated too)."""


# ---------------------------------------------------------------------------------------------
# Fast: the pieces, with MuJoCo's own camera code as the oracle


def test_the_camera_plugin_tracks_the_biped_wherever_it_walks():
    """The plugin's camera, updated by mjv_updateScene as the browser does, looks at the biped's
    centre of mass 5 m down the walk; the camera the viewer starts with looks at the origin."""
    import mujoco
    from mujoco.studio import messages

    model = mujoco.MjModel.from_xml_path(str(ROOT / "mjcf" / "biped3.xml"))
    data = mujoco.MjData(model)
    data.qpos[model.joint("root_x").qposadr[0]] = 5.0
    mujoco.mj_forward(model, data)
    plugin = replay.follow_camera_plugin()
    plugin.viewer = SimpleNamespace(camera=mujoco.MjvCamera(), camera_index=-3)
    scene = mujoco.MjvScene(model, maxgeom=100)

    def lookat(camera) -> np.ndarray:
        mujoco.mjv_updateScene(model, data, mujoco.MjvOption(), None, camera, mujoco.mjtCatBit.mjCAT_ALL, scene)
        return np.array(camera.lookat)

    assert abs(lookat(mujoco.MjvCamera())[0]) < 1.0  # the default camera: the biped has walked out of its view
    plugin.on_post_model(messages.PostModelEvent(model=model, data=data, path=""))
    hip = model.joint("root_x").id
    com = data.subtree_com[model.jnt_bodyid[hip]]
    np.testing.assert_allclose(lookat(plugin.viewer.camera), com, atol=1e-9)
    assert com[0] > 4.5
    from mujoco.studio import ux

    assert plugin.viewer.camera_index == ux.TRACKING_CAMERA_IDX


def test_terminal_codes_are_removed_from_a_log():
    """MuJoCo's banner line, as it prints it: the URL inside an OSC 8 hyperlink."""
    url = "http://localhost:8080/"
    line = f"|   Local:  \033]8;;{url}\033\\{url}\033]8;;\033\\        |\n\033[1mbold\033[0m\n"
    out = io.StringIO()
    assert replay.PlainText(out).write(line) == len(line)
    assert out.getvalue() == f"|   Local:  {url}        |\nbold\n"


def test_replay_of_a_comparison_folder_says_it_is_not_a_run_folder(tmp_path):
    runs = []
    for name in ("a", "b"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "metrics.json").write_text((RECORDED / "optimized.metrics.json").read_text())
        runs.append(str(tmp_path / name))
    out = tmp_path / "cmp"
    assert compare.main([*runs, "--out", str(out)]) == 0
    with pytest.raises(SpecError) as err:
        replay.load_replay(out)
    text = str(err.value)
    assert "not a run folder" in text and "comparison folder" in text and "python -m hzd_mj.run" in text
    assert "--no-mujoco" not in text
    proc = subprocess.run([sys.executable, "-m", "hzd_mj.replay", str(out), "--check"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "comparison folder" in proc.stderr, proc.stderr


# ---------------------------------------------------------------------------------------------
# Slow: a real run, served, and looked at in headless Chromium


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _Browser:
    """Headless Chromium driven over the DevTools protocol: real time (a --virtual-time-budget
    runs the page's clock ahead of its WebSockets, which then never connect in time)."""

    def __init__(self, binary: str, profile: Path):
        from websockets.sync.client import connect

        self.port = _free_port()
        self.proc = subprocess.Popen(
            [binary, "--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist",
             "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync",
             f"--user-data-dir={profile}", "--window-size=1280,720", f"--remote-debugging-port={self.port}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 60
        while True:
            try:
                targets = json.load(urllib.request.urlopen(f"http://127.0.0.1:{self.port}/json", timeout=2))
                page = next(t for t in targets if t["type"] == "page")
                break
            except (OSError, StopIteration, ValueError):
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)
        self.stack = contextlib.ExitStack()
        self.ws = self.stack.enter_context(connect(page["webSocketDebuggerUrl"], max_size=None))
        self.ids = itertools.count(1)

    def call(self, method: str, **params) -> dict:
        i = next(self.ids)
        self.ws.send(json.dumps({"id": i, "method": method, "params": params}))
        while True:
            message = json.loads(self.ws.recv(timeout=60))
            if message.get("id") == i:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return message["result"]

    def screenshot(self, path: Path) -> np.ndarray:
        import matplotlib.image

        path.write_bytes(base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"]))
        return np.round(matplotlib.image.imread(path)[..., :3] * 255).astype(int)

    def close(self) -> None:
        self.stack.close()
        self.proc.terminate()
        self.proc.wait(30)


def _legs(image: np.ndarray) -> np.ndarray:
    view = image[: image.shape[0] - STATUS_BAR_PX]
    return (view.max(axis=-1) - view.min(axis=-1)) > SATURATION


@pytest.mark.slow
def test_web_replay_streams_the_walk_to_a_browser_with_the_biped_in_view(tmp_path):
    """The run's walk served with --web at 4x, looped (3.6 s a loop), seen by headless Chromium
    over more than two loops: every screenshot shows the whole biped in the middle of the view
    (the camera follows it to the end of its 10 m walk), and the pose moves from one screenshot
    to the next (the state streams). The URL is printed without escape codes into a log."""
    binary = _chromium()
    if binary is None:
        pytest.skip("chromium not found: install it with `apt-get update && apt-get install -y --no-install-recommends chromium`")
    pytest.importorskip("websockets.sync.client", reason="the DevTools client needs websockets (MuJoCo Studio's web server uses it)")
    run = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "hzd_mj.run", str(ROOT / "gaits" / "optimized.json"), "--out", str(run),
                           "--no-video", "--quiet"], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    import dataclasses

    from mujoco.studio import viewer_protocol

    if "private" not in {f.name for f in dataclasses.fields(viewer_protocol.ViewerConfig)}:
        # MuJoCo 4.0: no private mode, so --web refuses in one line rather than serve to every interface
        refused = subprocess.run([sys.executable, "-m", "hzd_mj.replay", str(run), "--web"], capture_output=True, text=True, timeout=120)
        assert refused.returncode == 2 and "private mode" in refused.stderr and len(refused.stderr.strip().splitlines()) == 1, refused.stderr
        return
    port = _free_port()
    log = tmp_path / "replay.log"
    with log.open("w") as f:
        server = subprocess.Popen([sys.executable, "-m", "hzd_mj.replay", str(run), "--web", "--port", str(port), "--speed", "4", "--loop"],
                                  stdout=f, stderr=subprocess.STDOUT, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    browser = None
    try:
        url = f"http://localhost:{port}/"
        deadline = time.monotonic() + 120
        while url not in log.read_text(errors="replace"):
            assert server.poll() is None and time.monotonic() < deadline, log.read_text(errors="replace")
            time.sleep(0.5)
        text = log.read_text(errors="replace")
        assert "\x1b" not in text, repr(text[:400])  # a log gets plain text, no terminal escape codes
        assert any(line.strip("| ").startswith("Local:") and line.split()[-2] == url for line in text.splitlines()), text
        browser = _Browser(binary, tmp_path / "chromium-profile")
        browser.call("Page.navigate", url=url)
        deadline, k = time.monotonic() + 180, 0  # the WebAssembly client loads, connects and gets the first states
        while True:
            try:
                legs = _legs(browser.screenshot(tmp_path / "first.png"))
            except RuntimeError:  # the page is still loading: no page to capture yet
                legs = np.zeros((1, 1), bool)
            if legs.sum() >= BIPED_PIXELS:
                break
            assert time.monotonic() < deadline, f"no biped in the browser after 180 s ({legs.sum()} leg pixels): see {tmp_path / 'first.png'}"
            time.sleep(1.0)
        masks, times = [], []
        start = time.monotonic()
        while len(masks) < SHOTS or times[-1] < LOOP_S:  # more than a loop of the walk
            legs = _legs(browser.screenshot(tmp_path / f"shot{len(masks)}.png"))
            times.append(time.monotonic() - start)
            ys, xs = np.nonzero(legs)
            name = f"shot{len(masks)}.png at {times[-1]:.1f} s"
            assert legs.sum() >= BIPED_PIXELS, f"{name}: {legs.sum()} leg pixels"
            assert 0.3 < xs.mean() / legs.shape[1] < 0.7, f"{name}: the biped is off centre (x at {xs.mean() / legs.shape[1]:.2f})"
            masks.append(legs)
        moved = [np.count_nonzero(a ^ b) for a, b in zip(masks, masks[1:])]
        assert max(moved) > 200, f"the pose did not change between screenshots: {moved} pixels (at {times} s)"
        assert server.poll() is None
    finally:
        if browser is not None:
            browser.close()
        server.terminate()
        server.wait(30)

"""Videos: rendered offscreen through EGL, decodable, the expected length, not blank; and a run
on a machine without offscreen rendering finishes without video unless video was asked for."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest

pytestmark = pytest.mark.slow  # end-to-end runs of the command (the fast subset leaves them out)

ROOT = Path(__file__).resolve().parents[1]
RENDER = {"width": 160, "height": 120, "fps": 10, "slowmo_factor": 5}
FOOTSTRIKES = 2
BLANK_STD = 5.0
"""A frame whose pixel standard deviation is below this (of 255) is blank: a rendered biped on the
checkered floor under a gradient sky measures 40-70."""


def _read(path: Path) -> np.ndarray:
    frames = imageio_ffmpeg.read_frames(str(path))
    meta = next(frames)
    width, height = meta["size"]
    return np.array([np.frombuffer(f, dtype=np.uint8).reshape(height, width, 3) for f in frames])


def _run(gait: Path, out: Path, *extra, env=None):
    return subprocess.run(
        [sys.executable, "-m", "hzd_mj.run", str(gait), "--out", str(out), "--quiet", *extra],
        cwd=ROOT, capture_output=True, text=True, timeout=600, env=env,
    )


@pytest.fixture(scope="module")
def explicit_gait(tmp_path_factory):
    """The optimized example as an explicit Bézier gait (optimized once), short walks, small video."""
    tmp = tmp_path_factory.mktemp("render")
    proc = _run(ROOT / "gaits" / "optimized.json", tmp / "opt", "--no-mujoco", "--no-video", "--steps", "1")
    assert proc.returncode == 0, proc.stderr
    spec = json.loads((tmp / "opt" / "gait_resolved.json").read_text())
    spec["simulation"]["steps"] = FOOTSTRIKES
    spec["mujoco"]["steps"] = FOOTSTRIKES
    spec.pop("render")
    path = tmp / "explicit.json"
    path.write_text(json.dumps(spec))
    with_render = tmp / "explicit_render.json"
    with_render.write_text(json.dumps({**spec, "render": RENDER}))
    return tmp, path, with_render


def test_videos_decode_with_the_expected_frames(explicit_gait):
    tmp, _, gait = explicit_gait
    out = tmp / "video"
    proc = _run(gait, out)
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    video = metrics["video"]
    walk = _read(out / "mujoco.mp4")
    assert walk.shape[1:] == (RENDER["height"], RENDER["width"], 3)
    simulated = metrics["mujoco"]["simulated_s"]
    assert len(walk) == video["mujoco_mp4"]["frames"] == len(np.arange(0.0, simulated, 1.0 / RENDER["fps"]))
    stds = walk.reshape(len(walk), -1).std(axis=1)
    assert np.all(stds > BLANK_STD), stds.min()
    assert np.any(np.abs(np.diff(walk.astype(float), axis=0)).mean(axis=(1, 2, 3)) > 0.1)  # it moves
    slow = _read(out / "impact_slowmo.mp4")
    coarse = int(round(0.1 * RENDER["slowmo_factor"] * RENDER["fps"]))  # 0.03 s before + 0.07 s after, at the factor
    assert len(slow) == video["impact_slowmo_mp4"]["frames"] > coarse + 50  # and one frame per 50 µs over the transient
    assert np.all(slow.reshape(len(slow), -1).std(axis=1) > BLANK_STD)
    # the ghost-lag still: at MuJoCo's last footstrike the analytic step has (its period - MuJoCo's step) left
    still = video["ghost_lag_png"]
    from PIL import Image

    pixels = np.asarray(Image.open(out / still["file"]))
    assert pixels.shape == (RENDER["height"], RENDER["width"], 3) and pixels.std() > BLANK_STD
    impacts = metrics["mujoco"]["impacts"]
    assert still["footstrike"] == impacts[-1]["index"]
    period = metrics["zero_dynamics"]["period_s"]
    assert still["analytic_time_left_s"] == pytest.approx(period - still["mujoco_step_s"], abs=2e-3)
    assert still["mujoco_step_s"] < period  # MuJoCo's soft footstrikes make its steps shorter (docs/validation.md section 1)
    assert 0.0 < still["ghost_swing_foot_height_m"] < 0.1  # the analytic swing foot is still in the air


def _no_gl_env():
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    env["MUJOCO_GL"] = "glx"  # no X display here: MuJoCo cannot make an OpenGL context
    return env


def test_without_offscreen_rendering_the_run_finishes_without_video(explicit_gait):
    tmp, gait, _ = explicit_gait
    out = tmp / "novideo"
    proc = _run(gait, out, env=_no_gl_env())
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["video"]["skipped"].startswith("no video:")
    assert not (out / "mujoco.mp4").exists()
    assert metrics["mujoco"]["steps_completed"] == FOOTSTRIKES


def test_video_explicitly_requested_fails_a_check_without_rendering(explicit_gait):
    tmp, gait, _ = explicit_gait
    out = tmp / "required"
    proc = _run(gait, out, "--video", env=_no_gl_env())
    assert proc.returncode == 1, proc.stderr
    failed = [c for c in json.loads((out / "metrics.json").read_text())["checks"] if not c["passed"]]
    assert [c["name"] for c in failed] == ["video rendered"]


def test_every_frame_of_a_walk_longer_than_the_analytic_one_has_its_ghost():
    """The analytic walk is shorter than MuJoCo's (2 steps against 4 footstrikes here, 10 against
    20 in gaits/optimized.json): past its end the ghost is its last step again, never missing."""
    from dataclasses import replace

    from hzd_mj.engine.mujoco import mjcf
    from hzd_mj.engine.walk import walker
    from hzd_mj.hzd import zero_dynamics
    from hzd_mj.hzd.simulate import pre_impact_start, simulate
    from hzd_mj.product.figures.render import _Ghost
    from hzd_mj.product.input.gait_file import load_spec, resolve_gait

    spec = load_spec(ROOT / "gaits" / "optimized_resolved.json")
    gait = resolve_gait(spec.gait, spec.model).gait
    zd = zero_dynamics.analyze(gait, spec.model)
    sim = replace(spec.simulation, steps=2)
    q0, dq0 = pre_impact_start(gait, zd.dtheta_minus)
    analytic = simulate(gait, spec.model, spec.controller, sim, q0, dq0)
    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    model = mjcf.build_model(spec.model, spec.mujoco)
    result = walker.walk(model, gait, spec.controller, spec.model, spec.mujoco, orb.q[0], orb.dq[0], 4, zd.period_s)
    ghost = _Ghost(analytic, result, mjcf.Indices.of(model), spec.model)
    log = result.log
    frames = np.linspace(0.0, log["t"][-1], 60)
    missing = [t for t in frames if ghost.qpos(t, log["qpos"][np.searchsorted(log["t"], t, side="right") - 1],
                                                 int(log["stance"][np.searchsorted(log["t"], t, side="right") - 1])) is None]
    assert result.steps_completed == 4 and analytic.steps_completed == 2 and missing == []

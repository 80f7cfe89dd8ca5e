"""Headless video of the MuJoCo walk: the analytic reference as a translucent ghost, contact
force bars (from the contact point along the force, 1 m per body weight) and an on-screen
readout; and a slow-motion footstrike.

Rendering is offscreen through EGL. ``MUJOCO_GL=egl`` must be in the environment before mujoco
is first imported, and ``hzd_mj.run`` sets it at start-up. This works on a CPU-only machine
with Mesa and on a GPU. Two presets:

* ``fast`` (the default): no shadows, no reflections, no multisampling (``offsamples = 0``);
* ``quality``: MuJoCo's defaults (shadows, reflections, 4x multisampling).

The ghost is the analytic full-order walk at the same time since the start of the current
step, placed on MuJoCo's current stance foot, so the two overlap when they agree.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from ..engine.coordinates import mujoco_state
from ..engine.mjcf import Indices
from ..engine.walker import WalkResult
from ..model.params import BipedParams
from .render_settings import RenderSettings

__all__ = [
    "ARROW_MAX", "ARROW_Y", "FORCE_SCALE", "GHOST_RGBA", "SLOWMO_WINDOW_S", "UNAVAILABLE", "render_walk",
    "VideoRenderer",
]

UNAVAILABLE = (mujoco.FatalError, RuntimeError, OSError, ImportError, AttributeError)
"""What rendering raises where offscreen rendering is unavailable (no EGL, display or ffmpeg)."""
FORCE_SCALE = 1.0 / 343.0
"""Arrow length per newton [m/N]: the biped's weight (35 kg x 9.81) draws one metre."""
ARROW_Y = -0.08
"""Arrows are drawn this far toward the camera [m], in front of the legs they would hide behind."""
ARROW_MAX = 1.5
"""Longest arrow drawn [m]: footstrike forces reach ten times the weight."""
GHOST_RGBA = (0.55, 0.75, 1.0, 0.28)
"""Colour and opacity of the analytic ghost."""
SLOWMO_WINDOW_S = (0.03, 0.07)
"""Simulated time shown before and after the slow-motion footstrike's first contact [s]."""


class VideoRenderer:
    """An offscreen renderer for the twin's model (a resource: use it in a ``with`` block)."""

    def __init__(self, model: mujoco.MjModel, settings: RenderSettings):
        self.model = model
        self.settings = settings
        self._offsamples = model.vis.quality.offsamples
        if settings.preset == "fast":
            model.vis.quality.offsamples = 0
        self.renderer = mujoco.Renderer(model, settings.height, settings.width)
        self.data = mujoco.MjData(model)
        self.ghost = mujoco.MjData(model)
        self.option = mujoco.MjvOption()
        self.perturb = mujoco.MjvPerturb()
        self.idx = Indices.of(model)

    def close(self) -> None:
        self.renderer.close()
        self.model.vis.quality.offsamples = self._offsamples

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def frame(self, qpos, ghost_qpos=None, forces=(), text: str = "") -> np.ndarray:
        """One RGB frame (height, width, 3) uint8 of state qpos, with a ghost and force arrows."""
        m, d, scn = self.model, self.data, self.renderer.scene
        d.qpos[:] = qpos
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)  # the trackcom camera follows the subtree centre of mass
        mujoco.mj_camlight(m, d)
        self.renderer.update_scene(d, camera="track", scene_option=self.option)
        fast = self.settings.preset == "fast"
        scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = not fast
        scn.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = not fast
        if ghost_qpos is not None and self.settings.ghost:
            self.ghost.qpos[:] = ghost_qpos
            mujoco.mj_kinematics(m, self.ghost)
            first = scn.ngeom
            mujoco.mjv_addGeoms(m, self.ghost, self.option, self.perturb, int(mujoco.mjtCatBit.mjCAT_DYNAMIC), scn)
            for i in range(first, scn.ngeom):
                scn.geoms[i].rgba[:] = GHOST_RGBA
                scn.geoms[i].matid = -1
        if self.settings.forces:
            for point, force in forces:
                if scn.ngeom >= scn.maxgeom or np.hypot(*force) < 1e-6:
                    continue
                g = scn.geoms[scn.ngeom]
                # a capsule from the contact point along the force: MuJoCo 4 draws arrow geoms at
                # about a quarter of the length mjv_connector gives them, capsules at the true length
                bar = mujoco.mjtGeom.mjGEOM_CAPSULE
                mujoco.mjv_initGeom(g, bar, np.zeros(3), np.zeros(3), np.eye(3).ravel(), np.array([1.0, 0.55, 0.0, 0.9], dtype=np.float32))
                start = np.array([point[0], ARROW_Y, point[1]])
                vec = FORCE_SCALE * np.array([force[0], 0.0, force[1]])
                end = start + vec * min(1.0, ARROW_MAX / max(np.linalg.norm(vec), 1e-12))
                mujoco.mjv_connector(g, bar, 0.012, start, end)
                scn.ngeom += 1
        pixels = self.renderer.render()
        return _draw_text(pixels, text) if text else pixels


def _draw_text(pixels: np.ndarray, text: str) -> np.ndarray:
    from PIL import Image, ImageDraw

    image = Image.fromarray(pixels)
    draw = ImageDraw.Draw(image)
    lines = text.split("\n")
    height = 14 * len(lines) + 8
    draw.rectangle([0, 0, image.width, height], fill=(255, 255, 255))
    for k, line in enumerate(lines):
        draw.text((6, 4 + 14 * k), line, fill=(20, 20, 20))
    return np.asarray(image)


def _tip(qpos, idx: Indices, leg: int, params: BipedParams) -> np.ndarray:
    hx = qpos[idx.qpos[0]] + idx.hip_offset[0]
    hz = qpos[idx.qpos[1]] + idx.hip_offset[1]
    a = qpos[idx.qpos[2]] + qpos[idx.qpos[3 + leg]]
    return np.array([hx + params.r * math.sin(a), hz - params.r * math.cos(a)])


class _Ghost:
    """The analytic walk at the same time within the current step, on MuJoCo's stance foot."""

    def __init__(self, analytic, result: WalkResult, idx: Indices, params: BipedParams):
        self.analytic, self.idx, self.params = analytic, idx, params
        self.strike_t = np.array([s.t_contact for s in result.strikes])
        self.step_start = {s.index: s.t_start for s in analytic.steps}

    def qpos(self, t: float, qpos_mj: np.ndarray, stance: int) -> np.ndarray | None:
        an = self.analytic
        k = int(np.searchsorted(self.strike_t, t, side="right"))  # MuJoCo footstrikes so far
        step = k + 1
        if step not in self.step_start:
            return None
        sel = an.step_index == step
        ts = an.t[sel]
        t_an = min(self.step_start[step] + (t - (self.strike_t[k - 1] if k > 0 else 0.0)), ts[-1])
        i = min(int(np.searchsorted(ts, t_an)), len(ts) - 1)
        q, dq = an.q[sel][i], an.dq[sel][i]
        foot = _tip(qpos_mj, self.idx, stance, self.params)
        return mujoco_state(q, dq, stance, foot, self.idx, self.params, nq=len(qpos_mj))[0]


def _frames_from(
    times: np.ndarray, samples: dict, video: VideoRenderer, ghost: _Ghost | None, params: BipedParams, label: str, progress=None
) -> list[np.ndarray]:
    idx = video.idx
    frames = []
    t_log = samples["t"]
    for n, t in enumerate(times):
        i = max(0, min(int(np.searchsorted(t_log, t, side="right")) - 1, len(t_log) - 1))
        qpos, stance = samples["qpos"][i], int(samples["stance"][i])
        forces = []
        pen = 0.0
        for leg, key in ((0, "force_a"), (1, "force_b")):
            f = samples[key][i]
            tip = _tip(qpos, idx, leg, params)
            forces.append(((tip[0], 0.0), f))
            if leg == stance:
                pen = samples["pen_a" if leg == 0 else "pen_b"][i]
        ghost_q = ghost.qpos(t, qpos, stance) if ghost is not None else None
        text = (
            f"t = {t:7.4f} s   step {int(np.searchsorted(ghost.strike_t, t, side='right')) + 1 if ghost else '-'}"
            f"   stance penetration {pen * 1e3:6.3f} mm\n{label}"
        )
        frames.append(video.frame(qpos, ghost_q, forces, text))
        if progress is not None and (n + 1) % 10 == 0:
            progress(n + 1, len(times))
    if progress is not None:
        progress(len(times), len(times))
    return frames


def _write(path: Path, frames: list[np.ndarray], fps: float) -> None:
    import imageio_ffmpeg
    import mediapy

    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    mediapy.write_video(str(path), frames, fps=fps)


def render_walk(
    model: mujoco.MjModel,
    result: WalkResult,
    analytic,
    params: BipedParams,
    settings: RenderSettings,
    out_dir: Path,
    progress=None,
) -> dict:
    """Write ``mujoco.mp4`` (and ``impact_slowmo.mp4``); return what was written, frame counts."""
    log = result.log
    end = float(log["t"][-1])
    duration = min(end, settings.duration_s) if settings.duration_s else end
    times = np.arange(0.0, duration, 1.0 / settings.fps)
    out: dict = {"preset": settings.preset, "width": settings.width, "height": settings.height, "fps": settings.fps}
    with VideoRenderer(model, settings) as video:
        ghost = _Ghost(analytic, result, video.idx, params) if settings.ghost else None
        label = "MuJoCo (solid), analytic reference (ghost), contact forces (orange, 1 m = body weight)"
        frames = _frames_from(times, log, video, ghost, params, label, progress)
        _write(out_dir / "mujoco.mp4", frames, settings.fps)
        out["mujoco_mp4"] = {"file": "mujoco.mp4", "frames": len(frames), "simulated_s": duration}
        done = [s for s in result.strikes if s.done]
        if settings.slowmo and done:
            k = settings.slowmo_strike if settings.slowmo_strike else done[len(done) // 2].index
            strike = next((s for s in done if s.index == k), done[len(done) // 2])
            fine = strike.fine.arrays()
            before, after = SLOWMO_WINDOW_S
            t0, t1 = strike.t_contact - before, strike.t_contact + after
            merged = _merge(log, fine, strike, t0, t1)
            n = int(round((t1 - t0) * settings.slowmo_factor * settings.fps))
            times = np.linspace(t0, t1, max(n, 2))
            text = f"footstrike {strike.index}, slowed down {settings.slowmo_factor:g}x"
            frames = _frames_from(times, merged, video, ghost, params, text)
            _write(out_dir / "impact_slowmo.mp4", frames, settings.fps)
            out["impact_slowmo_mp4"] = {"file": "impact_slowmo.mp4", "frames": len(frames), "footstrike": strike.index, "factor": settings.slowmo_factor}
    return out


def _merge(log: dict, fine: dict, strike, t0: float, t1: float) -> dict:
    """Tick-log samples in [t0, t1] with the footstrike's per-physics-step samples spliced in."""
    sel = (log["t"] >= t0 - 2e-3) & (log["t"] <= t1)
    stance_after = strike.new_leg
    fine_cols = {
        "t": fine["t"],
        "qpos": fine["qpos"],
        "stance": np.where(fine["t"] >= strike.t_contact, stance_after, 1 - stance_after),
        "force_a": fine["force"][:, 0, :],
        "force_b": fine["force"][:, 1, :],
        "pen_a": np.where(fine["contact"][:, 0], -fine["dist"][:, 0], 0.0),
        "pen_b": np.where(fine["contact"][:, 1], -fine["dist"][:, 1], 0.0),
    }
    lo, hi = fine["t"][0], fine["t"][-1]
    keep = sel & ((log["t"] < lo) | (log["t"] > hi))
    merged = {k: np.concatenate([log[k][keep], fine_cols[k]]) for k in fine_cols}
    order = np.argsort(merged["t"], kind="stable")
    return {k: v[order] for k, v in merged.items()}

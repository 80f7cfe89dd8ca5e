"""Headless video of the MuJoCo walk: the analytic reference as a translucent ghost, contact
force bars (beside each loaded foot: half a metre per body weight up to one weight, then half a
metre more per factor of ten, so that the stance force and a footstrike's peak of tens of
weights both show, neither clipped) and an on-screen readout
(simulated time, step, stance force and penetration); and a slow-motion footstrike that slows
down several hundred times over the contact transient, so that every frame shows 50 µs of it.

The camera follows the centre of mass at a fixed height and distance, framed on the biped
(ground at the bottom, the torso near the top). A walk that falls ends on a held frame with
the fall's reason stamped on it.

Rendering is offscreen through EGL. ``MUJOCO_GL=egl`` must be in the environment before mujoco
is first imported, and ``hzd_mj.run`` sets it at start-up. This works on a CPU-only machine
with Mesa and on a GPU. Two presets:

* ``fast`` (the default): no shadows, no reflections, no multisampling (``offsamples = 0``);
* ``quality``: MuJoCo's defaults (shadows, reflections, 4x multisampling).

The ghost is the analytic full-order walk at the same time since the start of the current
step, placed on MuJoCo's current stance foot, so the two overlap when they agree. MuJoCo steps
beyond the analytic walk's last get that last (converged) step again, so every frame has its
ghost.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from ...engine.api import Indices, WalkResult, mujoco_state
from ...model.params import BipedParams
from ...engine.registry import MUJOCO, Engine
from .render_settings import RenderSettings, threaded_gl

__all__ = [
    "ARROW_Y", "BAR_OFFSET_X", "BAR_PER_WEIGHT", "CAMERA_DISTANCE", "CAMERA_ELEVATION", "CAMERA_LOOKAT_Z", "ENCODER_ARGS", "FALL_HOLD_S",
    "FORCE_LEGEND", "GHOST_RGBA", "SLOWMO_FRAME_S", "SLOWMO_MAX_FINE_FRAMES", "SLOWMO_WINDOW_S", "UNAVAILABLE", "bar_length",
    "render_robot_walk", "render_walk", "slowmo_times", "VideoRenderer",
]

_GLError: type[Exception] = RuntimeError  # without PyOpenGL, mujoco's own GL platforms raise the errors below
try:  # PyOpenGL's errors (NullFunctionError: an OSMesa or GL library that loads but cannot make a context)
    from OpenGL.error import Error as _PyOpenGLError

    _GLError = _PyOpenGLError
except ImportError:
    pass
UNAVAILABLE = (mujoco.FatalError, RuntimeError, OSError, ImportError, AttributeError, _GLError)
"""What rendering raises where offscreen rendering is unavailable (no EGL, display or ffmpeg)."""
BAR_PER_WEIGHT = 0.5
"""Force-bar length of one body weight [m]; each further factor of ten adds as much (bar_length)."""
BAR_OFFSET_X = 0.16
"""Force bars start this far from the contact point [m], on the side away from the hip: a bar
drawn from the foot itself would lie along that foot's leg and hide the contact."""
ARROW_Y = -0.08
"""Bars are drawn this far toward the camera [m], in front of the legs."""
FORCE_LEGEND = "force bars: 0.5 m = 1 body weight, +0.5 m per factor 10 above (10 weights 1 m, 100 weights 1.5 m)"
"""How to read a bar's length, on every frame."""
CAMERA_LOOKAT_Z = 0.74
"""Height the camera looks at [m]: the biped (0 to about 1.6 m) fills the frame's height."""
CAMERA_DISTANCE = 2.7
"""Camera distance [m] from the point it looks at."""
CAMERA_ELEVATION = -10.0
"""Camera elevation [deg]: looking slightly down puts the horizon high, so the biped stands
against the floor rather than the sky."""
SLOWMO_FRAME_S = 5e-5
"""Simulated time per frame over the footstrike's transient [s]: 50 µs, 667x slower at 30 fps."""
ENCODER_ARGS = ("-preset", "veryfast")
"""x264 preset: 1.4x faster than the default (medium) and, for these frames, a smaller file."""
FALL_HOLD_S = 1.5
"""A walk that falls ends on its last frame held this long, with the fall's reason on it."""
GHOST_RGBA = (0.55, 0.75, 1.0, 0.28)
"""Colour and opacity of the analytic ghost."""
SLOWMO_WINDOW_S = (0.03, 0.07)
"""Simulated time shown before and after the slow-motion footstrike's first contact [s]."""
SLOWMO_MAX_FINE_FRAMES = 300
"""At most this many frames at SLOWMO_FRAME_S (15 ms of contact, 10 s of video at 30 fps): a
transient that never settles (a bouncing, falling walk) is shown this far, then at the coarse rate."""


def bar_length(force_n: float, weight_n: float) -> float:
    """Length [m] of a force bar: BAR_PER_WEIGHT per body weight up to one weight, then
    BAR_PER_WEIGHT more per factor of ten (continuous and increasing, so no force is clipped).

    Args:
      force_n: the force's magnitude [N].
      weight_n: the biped's weight M g [N].
    """
    w = force_n / weight_n
    return BAR_PER_WEIGHT * (w if w <= 1.0 else 1.0 + math.log10(w))


def add_ghost(m, data, qpos, option, perturb, scn) -> None:
    """Add the model at ``qpos`` (posed in ``data``) to the scene ``scn`` as a translucent ghost (``GHOST_RGBA``)."""
    data.qpos[:] = qpos
    mujoco.mj_kinematics(m, data)
    first = scn.ngeom
    mujoco.mjv_addGeoms(m, data, option, perturb, int(mujoco.mjtCatBit.mjCAT_DYNAMIC), scn)
    for i in range(first, scn.ngeom):
        scn.geoms[i].rgba[:] = GHOST_RGBA
        scn.geoms[i].matid = -1


def add_force_bars(scn, forces, weight: float) -> None:
    """Add a force bar per foot to the scene ``scn``: (contact point (x, z) [m], force (fx, fz)
    [N], side) each, side +1 beside the point ahead, -1 behind; its length ``bar_length`` of the
    force against the weight ``weight`` [N]."""
    for point, force, side in forces:
        norm = float(np.hypot(*force))
        if scn.ngeom >= scn.maxgeom or norm < 1e-6:
            continue
        g = scn.geoms[scn.ngeom]
        # a capsule beside the contact point along the force: MuJoCo 4 draws arrow geoms at
        # about a quarter of the length mjv_connector gives them, capsules at the true length
        bar = mujoco.mjtGeom.mjGEOM_CAPSULE
        mujoco.mjv_initGeom(g, bar, np.zeros(3), np.zeros(3), np.eye(3).ravel(), np.array([1.0, 0.45, 0.0, 1.0], dtype=np.float32))
        start = np.array([point[0] + side * BAR_OFFSET_X, ARROW_Y, point[1]])
        end = start + bar_length(norm, weight) / norm * np.array([force[0], 0.0, force[1]])
        mujoco.mjv_connector(g, bar, 0.02, start, end)
        scn.ngeom += 1


class VideoRenderer:
    """An offscreen renderer for the twin's model (a resource: use it in a ``with`` block)."""

    def __init__(self, model: mujoco.MjModel, settings: RenderSettings, distance: float = CAMERA_DISTANCE,
                 lookat_z: float = CAMERA_LOOKAT_Z):
        self.lookat_z = lookat_z
        self.model = model
        self.settings = settings
        self.weight = float(mujoco.mj_getTotalmass(model) * np.linalg.norm(model.opt.gravity))
        self._offsamples = model.vis.quality.offsamples
        if settings.preset == "fast":
            model.vis.quality.offsamples = 0
        self.renderer = mujoco.Renderer(model, settings.height, settings.width)
        self.data = mujoco.MjData(model)
        self.ghost = mujoco.MjData(model)
        self.option = mujoco.MjvOption()
        self.perturb = mujoco.MjvPerturb()
        self.idx = Indices.of(model)
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.azimuth, self.camera.elevation, self.camera.distance = 90.0, CAMERA_ELEVATION, distance

    def close(self) -> None:
        """Free the GL renderer and give the model back its own multisampling setting."""
        self.renderer.close()
        self.model.vis.quality.offsamples = self._offsamples

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def frame(self, qpos, ghost_qpos=None, forces=(), text: str = "") -> np.ndarray:
        """One RGB frame (height, width, 3) uint8 of state qpos, with a ghost and force bars.
        ``forces``: (contact point (x, z), force (fx, fz), side) per foot; side +1 draws the bar
        ahead of the point, -1 behind it.

        Args:
          qpos: (nq,) the twin's state (MuJoCo coordinates).
          ghost_qpos: (nq,) the analytic ghost's, or None (no ghost).
          forces: per foot: point (x, z) [m], force (fx, fz) [N], side.
          text: the banner's lines ("\n"-separated), or "" (no banner).
        """
        m, d, scn = self.model, self.data, self.renderer.scene
        d.qpos[:] = qpos
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)  # the camera follows the biped's centre of mass along the walk
        mujoco.mj_camlight(m, d)
        self.camera.lookat[:] = (float(d.subtree_com[1][0]), 0.0, self.lookat_z)
        self.renderer.update_scene(d, camera=self.camera, scene_option=self.option)
        fast = self.settings.preset == "fast"
        scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = not fast
        scn.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = not fast
        if ghost_qpos is not None and self.settings.ghost:
            add_ghost(m, self.ghost, ghost_qpos, self.option, self.perturb, scn)
        if self.settings.forces:
            add_force_bars(scn, forces, self.weight)
        pixels = self.renderer.render()
        return _draw_text(pixels, text) if text else pixels


_LINES: dict[tuple[str, int], np.ndarray] = {}
"""Rendered text lines by (text, width): the static label of a video is drawn once, not per frame."""


def _line(text: str, width: int) -> np.ndarray:
    key = (text, width)
    if key not in _LINES:
        from PIL import Image, ImageDraw

        image = Image.new("RGB", (width, 14), (255, 255, 255))
        ImageDraw.Draw(image).text((6, 0), text, fill=(200, 0, 0) if text.startswith("FELL") else (20, 20, 20), font=_font())
        if len(_LINES) > 64:
            _LINES.clear()
        _LINES[key] = np.asarray(image)
    return _LINES[key]


def _font():
    """DejaVu Sans (shipped with matplotlib), for "µm" and "τ": PIL's built-in font has neither."""
    global _FONT
    if _FONT is None:
        from PIL import ImageFont

        try:
            import matplotlib

            _FONT = ImageFont.truetype(str(Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"), 11)
        except OSError:  # no FreeType: the built-in font, with "um" for the micro sign
            _FONT = ImageFont.load_default()
    return _FONT


_FONT = None


def _micro_unit() -> str:
    from PIL import ImageFont

    return "um" if isinstance(_font(), ImageFont.ImageFont) else "µm"


def _draw_text(pixels: np.ndarray, text: str) -> np.ndarray:
    """The frame with a white banner of text lines at the top."""
    lines = text.split("\n")
    out = pixels.copy()
    width = out.shape[1]
    out[: 14 * len(lines) + 8] = 255
    for k, line in enumerate(lines):
        out[3 + 14 * k: 17 + 14 * k] = _line(line, width)
    return out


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

    def step_duration(self, step: int) -> float:
        """How long the analytic walk's step ``step`` lasts (past its last: the last's) [s]."""
        step = step if step in self.step_start else max(self.step_start)
        ts = self.analytic.t[self.analytic.step_index == step]
        return float(ts[-1] - ts[0])

    def qpos(self, t: float, qpos_mj: np.ndarray, stance: int) -> np.ndarray | None:
        an = self.analytic
        k = int(np.searchsorted(self.strike_t, t, side="right"))  # MuJoCo footstrikes so far
        step = k + 1
        if step not in self.step_start:  # past the analytic walk: its last (converged) step, repeated
            if not self.step_start:
                return None
            step = max(self.step_start)
        sel = an.step_index == step
        ts = an.t[sel]
        t_an = min(self.step_start[step] + (t - (self.strike_t[k - 1] if k > 0 else 0.0)), ts[-1])
        i = min(int(np.searchsorted(ts, t_an)), len(ts) - 1)
        q, dq = an.q[sel][i], an.dq[sel][i]
        foot = _tip(qpos_mj, self.idx, stance, self.params)
        return mujoco_state(q, dq, stance, foot, self.idx, self.params, nq=len(qpos_mj))[0]


def _frames_from(
    times: np.ndarray, samples: dict, video: VideoRenderer, ghost: _Ghost | None, params: BipedParams, label: str,
    progress=None, since: float | None = None, final: str | None = None, fps: float = 30.0, sink=None,
) -> list[np.ndarray] | int:
    """Frames at ``times``: each with the simulated time (and the time since ``since``, in ms),
    the step, the stance force and penetration. ``final``: a line stamped on the last frame,
    which is then held FALL_HOLD_S (a walk that fell). ``sink(frame)``: each frame goes there as it
    is made (the encoder) and the count is returned; without one, the list of frames."""
    idx = video.idx
    frames = _Frames(sink)
    t_log = samples["t"]
    mg = params.total_mass * params.g
    for n, t in enumerate(times):
        i = max(0, min(int(np.searchsorted(t_log, t, side="right")) - 1, len(t_log) - 1))
        qpos, stance = samples["qpos"][i], int(samples["stance"][i])
        j = i if i > 0 or len(t_log) < 2 else 1  # the first sample is the state before any contact solve: forces from the next
        forces = []
        pen = fn = 0.0
        for leg, key in ((0, "force_a"), (1, "force_b")):
            f = samples[key][j]
            tip = _tip(qpos, idx, leg, params)
            hip_x = qpos[idx.qpos[0]] + idx.hip_offset[0]
            forces.append(((tip[0], 0.0), f, 1.0 if tip[0] >= hip_x else -1.0))  # the bar on the side away from its leg
            if leg == stance:
                pen = samples["pen_a" if leg == 0 else "pen_b"][i]
                fn = float(f[1])
        ghost_q = ghost.qpos(t, qpos, stance) if ghost is not None else None
        clock = f"t = {t:.5f} s" + (f" ({1e3 * (t - since):+.3f} ms from first contact)" if since is not None else "")
        step = int(np.searchsorted(ghost.strike_t, t, side="right")) + 1 if ghost else "-"
        text = f"{clock}  step {step}  stance Fn {fn:.0f} N ({fn / mg:.2f} weights)  penetration {pen * 1e6:.1f} {_micro_unit()}\n{label}"
        if final is not None and n == len(times) - 1:
            text += f"\nFELL: {final}"
        frames.append(video.frame(qpos, ghost_q, forces, text))
        if progress is not None and (n + 1) % 10 == 0:
            progress(n + 1, len(times))
    if final is not None and frames:
        frames.hold(int(round(FALL_HOLD_S * fps)))
    if progress is not None:
        progress(len(times), len(times))
    return frames.result()


class _Frames:
    """Frames collected in a list, or passed on to a sink as they come (then only counted)."""

    def __init__(self, sink):
        self.sink, self.items, self.count, self.last = sink, [], 0, None

    def __bool__(self) -> bool:
        return self.count > 0

    def append(self, frame: np.ndarray) -> None:
        self.count += 1
        self.last = frame
        if self.sink is not None:
            self.sink(frame)
        else:
            self.items.append(frame)

    def hold(self, n: int) -> None:
        for _ in range(n):
            self.append(self.last)

    def result(self):
        return self.count if self.sink is not None else self.items


def slowmo_times(t_contact: float, t_end: float, factor: float, fps: float, t_last: float | None = None) -> np.ndarray:
    """Frame times of the slow motion: SLOWMO_WINDOW_S around the first contact at ``factor``,
    and from 1 ms before the contact to 2 ms after the transient's end ``t_end`` at one frame per
    SLOWMO_FRAME_S, at most SLOWMO_MAX_FINE_FRAMES of them. Nothing after ``t_last`` (the walk's
    last sample: a walk that falls soon after the footstrike).

    Args:
      t_contact: the footstrike's first contact [s].
      t_end: the end of its contact transient [s].
      factor: the slow motion's factor outside the fine window (times slower than real time).
      fps: the video's frame rate [1/s].
      t_last: the walk's last sample [s], or None.
    Returns:
      (n,) [s] sorted, unique simulated times, one per frame.
    """
    before, after = SLOWMO_WINDOW_S
    t0, t1 = t_contact - before, t_contact + after
    if t_last is not None:
        t1 = min(t1, t_last)
    a = t_contact - 1e-3
    b = min(t_end + 2e-3, t1, a + SLOWMO_MAX_FINE_FRAMES * SLOWMO_FRAME_S)
    coarse = 1.0 / (factor * fps)
    return np.unique(np.concatenate([np.arange(t0, a, coarse), np.arange(a, b, SLOWMO_FRAME_S), np.arange(b, t1 + 1e-12, coarse)]))


def _encoder(path: Path, settings: RenderSettings):
    """An mp4 writer (a context manager) whose ffmpeg encodes while the frames are still being
    rendered: it runs as its own process, on the other core."""
    import imageio_ffmpeg
    import mediapy

    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    return mediapy.VideoWriter(str(path), (settings.height, settings.width), fps=settings.fps, ffmpeg_args=list(ENCODER_ARGS))


def render_walk(
    model: mujoco.MjModel,
    result: WalkResult,
    analytic,
    params: BipedParams,
    settings: RenderSettings,
    out_dir: Path,
    progress=None,
    slow_progress=None,
    *,
    engine: Engine = MUJOCO,
) -> dict:
    """Write ``mujoco.mp4`` (and ``impact_slowmo.mp4``); return what was written, frame counts.
    ``progress(k, n)`` and ``slow_progress(k, n)``: after each tenth frame of each video.

    The slow motion renders in a second thread with its own model copy and GL context while this
    one renders the walk (rendering and encoding release the GIL): on two cores the two videos
    take about the time of the longer one.

    Args:
      model: the twin's model (walked).
      result: its walk (the tick log and the footstrikes).
      analytic: the analytic full-order walk (``HybridResult``), the ghost.
      params: the biped.
      settings: the gait file's render settings.
      out_dir: the folder the videos (and ghost_lag.png) are written into.
      progress: ``progress(k, n)`` for the walk's video, or None.
      slow_progress: the same for the slow motion, or None (``progress`` then).
    Returns:
      preset, width, height [px], fps [1/s], and per file written its dict (``mujoco_mp4``,
      ``impact_slowmo_mp4``, ``ghost_lag_png``: file, frames, simulated_s [s], ...).
    """
    import copy
    import threading

    out: dict = {"preset": settings.preset, "width": settings.width, "height": settings.height, "fps": settings.fps}
    done = [s for s in result.strikes if s.done]
    slow: dict = {}
    thread = None
    if settings.slowmo and done and not threaded_gl():  # GLFW/GLX: one context, on this thread only
        out["impact_slowmo_mp4"] = _slowmo_video(model, result, done, analytic, params, settings, out_dir, slow_progress or progress)
        done = []
    if settings.slowmo and done:
        twin = copy.copy(model)

        def body():
            try:
                slow["out"] = _slowmo_video(twin, result, done, analytic, params, settings, out_dir, slow_progress or progress)
            except BaseException as err:  # re-raised below, in the caller's thread
                slow["error"] = err

        thread = threading.Thread(target=body, name="hzd_mj-slowmo", daemon=True)
        thread.start()
    try:
        out["mujoco_mp4"] = _walk_video(model, result, analytic, params, settings, out_dir, progress, engine)
        if done and settings.ghost:
            out["ghost_lag_png"] = _ghost_lag_still(model, result, done[-1], analytic, params, settings, out_dir, engine)
    finally:
        if thread is not None:
            thread.join()
    if "error" in slow:
        raise slow["error"]
    if "out" in slow:
        out["impact_slowmo_mp4"] = slow["out"]
    return out


def _walk_video(model, result: WalkResult, analytic, params: BipedParams, settings: RenderSettings, out_dir: Path, progress,
                engine: Engine = MUJOCO) -> dict:
    log = result.log
    end = float(log["t"][-1])
    duration = min(end, settings.duration_s) if settings.duration_s else end
    times = np.arange(0.0, duration, 1.0 / settings.fps)
    with VideoRenderer(model, settings) as video:
        ghost = _Ghost(analytic, result, video.idx, params) if settings.ghost else None
        label = (f"{engine.label} (solid); the analytic walk (ghost) at the same time into the step, on its stance foot\n"
                 f"orange {FORCE_LEGEND}")
        fell = result.fell and duration >= end - 1e-9
        if fell and (not len(times) or times[-1] < end - 1e-9):
            times = np.append(times, end)  # the frame the walk ends on
        with _encoder(out_dir / "mujoco.mp4", settings) as writer:
            n = _frames_from(times, log, video, ghost, params, label, progress, final=result.fall_reason if fell else None,
                             fps=settings.fps, sink=writer.add_image)
    return {"file": "mujoco.mp4", "frames": n, "simulated_s": duration, "fall_stamped": bool(fell)}


GHOST_LAG_CAMERA = (1.9, 0.5)
"""Camera distance and the height it looks at [m] for the ghost-lag still: closer and lower than
the walk's, so the legs fill the frame, feet and hip included."""


def _ghost_lag_still(model, result: WalkResult, strike, analytic, params: BipedParams, settings: RenderSettings, out_dir: Path,
                     engine: Engine = MUJOCO) -> dict:
    """``ghost_lag.png``: the frame at MuJoCo's footstrike ``strike`` (the walk's last), closer in,
    where the ghost's lag is largest: MuJoCo's step is over, the analytic one is not. Its banner
    and the returned dict say by how much (time left in the analytic step, its swing-foot height)."""
    from PIL import Image

    t = strike.t_contact - 1e-6
    with VideoRenderer(model, settings, *GHOST_LAG_CAMERA) as video:
        ghost = _Ghost(analytic, result, video.idx, params)
        k = int(np.searchsorted(ghost.strike_t, t, side="right"))
        t_into = t - (ghost.strike_t[k - 1] if k > 0 else 0.0)
        i = max(0, int(np.searchsorted(result.log["t"], t, side="right")) - 1)
        qpos, stance = result.log["qpos"][i], int(result.log["stance"][i])
        ghost_q = ghost.qpos(t, qpos, stance)
        if ghost_q is None:
            return {"skipped": "no analytic walk to draw"}
        swing_z = float(_tip(ghost_q, video.idx, 1 - stance, params)[1])
        left = ghost.step_duration(k + 1) - t_into
        label = (f"{engine.label}'s footstrike {strike.index} (solid): its step took {1e3 * t_into:.0f} ms. The analytic walk (ghost) at the same "
                 f"time into its step\nhas {1e3 * left:.0f} ms ({100 * left / ghost.step_duration(k + 1):.1f} %) of it left, "
                 f"its swing foot {1e3 * swing_z:.0f} mm above the ground")
        frames = _frames_from(np.array([t]), result.log, video, ghost, params, label)
        assert isinstance(frames, list)  # no sink: _frames_from returns the frames themselves
        frame = frames[0]
    Image.fromarray(frame).save(out_dir / "ghost_lag.png")
    return {"file": "ghost_lag.png", "footstrike": strike.index, "t_s": t, "mujoco_step_s": t_into, "analytic_time_left_s": left,
            "ghost_swing_foot_height_m": swing_z}


def _slowmo_video(model, result: WalkResult, done: list, analytic, params: BipedParams, settings: RenderSettings, out_dir: Path,
                  progress) -> dict:
    k = settings.slowmo_strike if settings.slowmo_strike else done[len(done) // 2].index
    strike = next((s for s in done if s.index == k), done[len(done) // 2])
    fine = strike.fine.arrays()
    before, after = SLOWMO_WINDOW_S
    merged = _merge(result.log, fine, strike, strike.t_contact - before, strike.t_contact + after)
    t_end = strike.t_transient_end or strike.t_contact
    times = slowmo_times(strike.t_contact, t_end, settings.slowmo_factor, settings.fps, t_last=float(result.log["t"][-1]))
    slow = 1.0 / (SLOWMO_FRAME_S * settings.fps)
    cut = t_end + 2e-3 > strike.t_contact - 1e-3 + SLOWMO_MAX_FINE_FRAMES * SLOWMO_FRAME_S
    text = (f"footstrike {strike.index}: {settings.slowmo_factor:g}x slower, and {slow:.0f}x over the contact transient "
            f"({1e3 * SLOWMO_FRAME_S:g} ms per frame" + (f", its first {1e3 * SLOWMO_MAX_FINE_FRAMES * SLOWMO_FRAME_S:g} ms: "
                                                         f"it lasts {1e3 * (t_end - strike.t_contact):.0f} ms)" if cut else ")")
            + f"\norange {FORCE_LEGEND}")
    with VideoRenderer(model, settings) as video:
        ghost = _Ghost(analytic, result, video.idx, params) if settings.ghost else None
        with _encoder(out_dir / "impact_slowmo.mp4", settings) as writer:
            n = _frames_from(times, merged, video, ghost, params, text, progress, since=strike.t_contact, fps=settings.fps,
                             sink=writer.add_image)
    return {"file": "impact_slowmo.mp4", "frames": n, "footstrike": strike.index, "factor": settings.slowmo_factor,
            "transient_factor": slow, "transient_cut": bool(cut)}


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


def _robot_forces(m, d, sites, stance: int, force, force_other) -> list:
    """The force bars of a described robot's frame: each foot's site (``sites``, by side) with
    the floor's force on it (``force`` on side ``stance``, ``force_other`` on the other), the bar
    ahead of the front foot and behind the back one."""
    x = [float(d.site_xpos[sites[k]][0]) for k in (0, 1)]
    out = []
    for side, f in ((stance, force), (1 - stance, force_other)):
        point = (x[side], float(d.site_xpos[sites[side]][2]))
        out.append((point, np.asarray(f, dtype=float), 1.0 if x[side] >= x[1 - side] else -1.0))
    return out


class _RobotScene:
    """What a described robot's two videos share: the model written from the robot, the ghost,
    the feet's sites, the weight, and one frame's drawing."""

    def __init__(self, robot, mujoco_settings, mj_walk, settings, model, zd, engine_label: str):
        from ...engine.api import RobotGhost, robot_mjcf, robot_side_feet

        self.m = mujoco.MjModel.from_xml_string(robot_mjcf(robot, mujoco_settings))
        self.d, self.gd = mujoco.MjData(self.m), mujoco.MjData(self.m)
        self.settings = settings
        self.ghost = RobotGhost(model, zd, mj_walk, self.m) if model is not None and zd is not None and settings.ghost else None
        self.ghost_sites = [self.m.site(name).id for name in self.ghost.foot_sites] if self.ghost is not None else []
        self.sites = [self.m.site(f"{name}_tip").id for name in robot_side_feet(robot)]
        self.weight = float(mujoco.mj_getTotalmass(self.m) * np.linalg.norm(self.m.opt.gravity))
        self.option, self.perturb = mujoco.MjvOption(), mujoco.MjvPerturb()
        self.label = (f"{engine_label} (solid); the HZD orbit (ghost) at the same time into the step, on its stance foot"
                      if self.ghost is not None else f"{engine_label}")
        if settings.forces:
            self.label += f"\norange {FORCE_LEGEND}"

    def frame(self, renderer, t: float, qpos, forces: tuple | None, text: str) -> np.ndarray:
        """The frame at time ``t`` of MuJoCo's ``qpos``, with the ghost, and the force bars
        ``forces`` = (stance side, force on it, force on the other) when given."""
        m, d, scn = self.m, self.d, renderer.scene
        d.qpos[:] = qpos
        mujoco.mj_forward(m, d)
        renderer.update_scene(d, camera="track")
        if self.ghost is not None:
            ghost_qpos = self.ghost.qpos(t, float(d.site_xpos[self.ghost_sites[self.ghost.side_at(t)]][0]))
            add_ghost(m, self.gd, ghost_qpos, self.option, self.perturb, scn)
        if forces is not None and self.settings.forces:
            add_force_bars(scn, _robot_forces(m, d, self.sites, *forces), self.weight)
        return _draw_text(renderer.render(), f"{self.label}\n{text}")


def render_robot_walk(robot, mujoco_settings, mj_walk, settings, path: Path, progress=None, *, model=None, zd=None,
                      engine_label: str = "MuJoCo") -> dict:
    """mujoco.mp4: the walk's frames (``RobotMujocoWalk.frames``, one per video frame) from the
    tracking camera, with the HZD orbit as a translucent ghost at the same time into the step on
    the walk's stance foot (``engine.api.RobotGhost``; with ``model`` and ``zd``, unless
    ``settings.ghost`` is off), the floor's force on each foot as a bar at the last control tick
    (unless ``settings.forces`` is off) and a banner saying so; and, with ``settings.slowmo`` and
    the walk's ``fine`` record, impact_slowmo.mp4 beside it (``render_robot_slowmo``). Returns
    metrics.json's ``video`` section. Raises ``render.UNAVAILABLE``'s errors where offscreen
    rendering or ffmpeg is missing."""
    scene = _RobotScene(robot, mujoco_settings, mj_walk, settings, model, zd, engine_label)
    frames = list(mj_walk.frames)
    if settings.duration_s is not None:
        frames = [f for f in frames if f[0] <= settings.duration_s + 1e-9]
    log = mj_walk.log or {}
    ticks = np.asarray(log.get("t", []), dtype=float)
    starts = [f.t_pre for f in mj_walk.footstrikes]
    with mujoco.Renderer(scene.m, settings.height, settings.width) as renderer, _encoder(path, settings) as writer:
        for i, (t, qpos) in enumerate(frames):
            j = int(np.searchsorted(ticks, t, side="right")) - 1
            forces = (int(log["stance"][j]), log["force"][j], log["force_other"][j]) if j >= 0 and "force_other" in log else None
            step = int(np.searchsorted(starts, t, side="right")) + 1
            writer.add_image(scene.frame(renderer, t, qpos, forces, f"t = {t:.3f} s, step {step}"))
            if progress is not None:
                progress(i + 1, len(frames))
    out = {"file": path.name, "frames": len(frames), "width": settings.width, "height": settings.height, "fps": settings.fps}
    if settings.slowmo and mj_walk.fine is not None:
        out["slowmo"] = render_robot_slowmo(scene, mj_walk, settings, path.with_name("impact_slowmo.mp4"))
    return out


def render_robot_slowmo(scene: _RobotScene, mj_walk, settings, path: Path) -> dict:
    """impact_slowmo.mp4: the walk's recorded footstrike (``RobotMujocoWalk.fine``, every physics
    step) at ``slowmo_times``: ``settings.slowmo_factor`` slower around the first contact and one
    frame per SLOWMO_FRAME_S over the contact transient, with the ghost and each foot's force bar
    at every frame. Returns its ``video.slowmo`` record."""
    fine = mj_walk.fine
    t = np.asarray(fine["t"], dtype=float)
    times = slowmo_times(fine["t_contact"], fine["t_end"], settings.slowmo_factor, settings.fps, t_last=float(t[-1]))
    times = times[times >= t[0]]
    slow = 1.0 / (SLOWMO_FRAME_S * settings.fps)
    text = (f"footstrike {fine['index']}: {settings.slowmo_factor:g}x slower, and {slow:.0f}x over the contact transient "
            f"({1e3 * SLOWMO_FRAME_S:g} ms per frame)")
    with mujoco.Renderer(scene.m, settings.height, settings.width) as renderer, _encoder(path, settings) as writer:
        for tt in times:
            j = max(0, int(np.searchsorted(t, tt, side="right")) - 1)
            stance = int(fine["stance"][j])
            forces = (stance, fine["force"][j][stance], fine["force"][j][1 - stance])
            writer.add_image(scene.frame(renderer, float(t[j]), fine["qpos"][j], forces, f"{text}\nt = {t[j]:.5f} s"))
    return {"file": path.name, "frames": int(len(times)), "footstrike": int(fine["index"]), "factor": settings.slowmo_factor,
            "transient_factor": slow}

"""How a run's stages are timed and overlapped: the stage clock behind metrics.json's
``stage_wall_time_s``, and the video, rendered in a thread while the comparison, the figures
and the ladder run (rendering releases the GIL), cancelled before a failing run's folder goes."""

from __future__ import annotations

import time
from pathlib import Path

from ...records.metrics import Check
from ..input.gait_file import RunSpec

__all__ = ["Background", "Cancelled", "StageClock", "video_stage"]



class StageClock:
    """Wall time of each stage [s], in order (metrics.json ``stage_wall_time_s``)."""

    def __init__(self) -> None:
        self.times: dict[str, float] = {}
        self._name: str | None = None
        self._t = time.perf_counter()

    def mark(self, name: str | None) -> None:
        """End the current stage and start ``name`` (None: just end it)."""
        now = time.perf_counter()
        if self._name is not None:
            self.times[self._name] = round(self.times.get(self._name, 0.0) + now - self._t, 3)
        self._name, self._t = name, now


class Background:
    """``fn(stop)`` in a thread that overlaps the run's next stages (rendering releases the GIL);
    ``join`` returns its result or re-raises its exception, ``cancel`` asks it to stop and waits."""

    def __init__(self, fn):
        import threading

        self.stop = threading.Event()
        self.result, self.error = None, None

        def body():
            try:
                self.result = fn(self.stop)
            except BaseException as err:  # re-raised in the main thread by join
                self.error = err

        self.thread = threading.Thread(target=body, name="hzd_mj-video", daemon=True)
        self.thread.start()

    def join(self):
        """Wait for ``fn``; return its result, or raise its exception here."""
        self.thread.join()
        if self.error is not None:
            raise self.error
        return self.result

    def cancel(self) -> None:
        """Set ``stop`` and wait for the thread to end (its result and error are dropped)."""
        self.stop.set()
        self.thread.join()


class Cancelled(Exception):
    """The background work was asked to stop (the run is ending with an error or a signal)."""


def video_stage(spec: RunSpec, twin_run, analytic, out_dir: Path, progress, checks: list[Check], required: bool, stop=None):
    """Render mujoco.mp4 and impact_slowmo.mp4 offscreen (EGL). Without EGL the run goes on
    without video and says so, unless video was explicitly asked for (--video). ``progress``: the
    run's pipeline.Progress; ``stop``: a threading.Event that cancels the rendering.

    Args:
      spec: the parsed gait file (its ``render`` settings and model).
      twin_run: (the walked mujoco.MjModel, its ``WalkResult``), ``MujocoStage.twin_run``.
      analytic: the analytic full-order walk (``HybridResult``), drawn as the ghost.
      out_dir: the folder the videos are written into.
      progress: the run's pipeline.Progress.
      checks: the run's checks, appended to ("video rendered").
      required: a video not rendered is a failed check (--video, or a "render" section).
      stop: a threading.Event that cancels the rendering (``Cancelled``), or None.
    Returns:
      metrics.json's ``video`` section: ``render.render_walk``'s files and frame counts, or
      ``{"skipped": reason}``. A disk error (also in ffmpeg's words) is raised as an OSError.
    """
    from ..cli import disk_errno_in

    model, result = twin_run
    settings = spec.render
    progress.stage(f"video ({settings.width}x{settings.height}, {settings.fps} fps, {settings.preset} preset)")

    def no_video(err: Exception) -> dict:
        message = f"no video: offscreen rendering is not available here ({str(err).splitlines()[0]})"
        progress.stage(message)
        if required:
            checks.append(Check(name="video rendered", passed=False, detail=message))
        return {"skipped": message}

    try:
        from ..figures import render
    except (ImportError, OSError) as err:  # no EGL or ffmpeg library
        return no_video(err)
    def reporter(label: str):
        loop = progress.loop(label)

        def report(k: int, n: int) -> None:
            if stop is not None and stop.is_set():
                raise Cancelled("video cancelled")
            loop(k, n)
        return report

    try:
        out = render.render_walk(model, result, analytic, spec.model, settings, out_dir, progress=reporter("video frame"),
                                 slow_progress=reporter("slow-motion frame"), engine=spec.engine_entry)
    except render.UNAVAILABLE as err:  # no EGL, display or ffmpeg: the run goes on without video
        code = disk_errno_in(err)  # but a full disk is the disk's error, also in ffmpeg's words (exit 5)
        if code is not None:
            if isinstance(err, OSError) and err.errno == code:
                raise
            import os
            import re

            written = re.search(r"Error writing '([^']+)'", str(err))  # mediapy names the video
            raise OSError(code, f"{os.strerror(code)} (ffmpeg, writing the video)", written.group(1) if written else str(out_dir)) from None
        _remove_videos(out_dir)
        return no_video(err)
    checks.append(Check(name="video rendered", passed=True))
    return out


VIDEO_FILES = ("mujoco.mp4", "impact_slowmo.mp4", "ghost_lag.png")
"""What the video stage writes into the run's temporary folder."""


def _remove_videos(out_dir: Path) -> None:
    """After a video failed: what it had begun is removed from the run's temporary folder (ours),
    so that a run folder without video holds no half-written or empty mp4."""
    import os

    for name in VIDEO_FILES:
        try:
            os.unlink(out_dir / name)
        except OSError:
            pass

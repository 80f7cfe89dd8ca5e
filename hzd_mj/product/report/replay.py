"""Replay a run's MuJoCo walk in an interactive viewer.

usage: python -m hzd_mj.replay RUN_DIR [--web] [--port N] [--speed X] [--loop] [--check]

Reads RUN_DIR/biped3_run.xml (the model the run walked; robot_run.xml for a described robot's
run) and RUN_DIR/trajectory_mujoco.npz (its states at every control tick, in MuJoCo's
coordinates whatever the engine) and plays them back at --speed times real time (default 1; 0.05
is twenty times slower). Nothing is simulated again: every frame is a recorded state, so what
you see is what the run measured.

Viewers:
  (default)  MuJoCo's native viewer (mujoco.viewer) in a window: needs a display.
  --web      MuJoCo Studio's WebViewer (MuJoCo 4): serves the model and streams the replayed
             states (60 Hz) over HTTP and WebSockets at http://localhost:PORT (--port, default the
             first free port >= 8080); open it in a browser (WebGL 2). The camera tracks the
             biped from the side, so it stays in view to the end of the walk (turn and zoom it
             with the mouse). The walk starts when the server does: a browser opened later sees
             it from where it is (--loop to see it again). It needs no display or GPU on this
             machine, so it works over ssh with -L PORT:localhost:PORT. Only this machine can
             connect (private). Written to a log or a pipe, the URL is plain text. Ctrl-C stops it.
  --check    no viewer: load the model and the trajectory, step every frame headless, and print
             what would be replayed (frames, simulated time, footstrikes); exit 0 if it all
             loads and steps.

Exit codes: 0 done (the viewer was closed, or --check passed); 2 bad input (not a run folder,
such as a comparison or sweep folder, no MuJoCo trajectory in it, no display for the native
viewer: a one-line message says what to do); 4 internal error (one line, the traceback saved);
130/143/129 interrupted.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...engine import versions
from ...errors import SpecError
from ...folders import folder_kind

__all__ = ["CAMERA_AZIMUTH", "CAMERA_DISTANCE", "CAMERA_ELEVATION", "NOT_RUN_FOLDERS", "PlainText", "Replay", "TERMINAL_CODES",
           "follow_camera_plugin", "load_replay", "main"]

NOT_RUN_FOLDERS = {"compare": "a comparison folder (written by python -m hzd_mj.compare)",
                   "sweep": "a sweep folder (written by python -m hzd_mj.sweep)"}
"""The other folders hzd_mj writes (folders.folder_kind), which hold no walk to replay."""
OTHER_RUNS = {"compare": " (the comparison's \"run folder\" row names those it compares)"}
"""Where such a folder names the run folders to replay instead."""


@dataclass
class Replay:
    """A run's model and recorded MuJoCo states, ready to be shown frame by frame."""

    model: Any  # mujoco.MjModel (mujoco ships no type information: Any)
    data: Any  # mujoco.MjData
    t: np.ndarray  # (n,) [s]
    qpos: np.ndarray  # (n, nq)
    qvel: np.ndarray  # (n, nv)
    strikes: int  # footstrikes in the walk (stance changes)

    @property
    def frames(self) -> int:
        """How many recorded states (frames) there are."""
        return len(self.t)

    def show(self, k: int):
        """Put frame k's recorded state into ``data`` and compute its kinematics; return data."""
        import mujoco

        self.data.qpos[:] = self.qpos[k]
        self.data.qvel[:] = self.qvel[k]
        self.data.time = float(self.t[k])
        mujoco.mj_forward(self.model, self.data)
        return self.data

    def frame_at(self, t: float) -> int:
        """The last frame at or before simulated time t."""
        return int(np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.frames - 1))


def load_replay(run_dir: Path | str) -> Replay:
    """The model and trajectory of a run folder; SpecError (one line) when they are not there."""
    import mujoco

    from .document import read_regular_file

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise SpecError(f"replay: {run_dir} is not a folder; give a run folder written by python -m hzd_mj.run")
    kind = folder_kind(run_dir)
    if kind in NOT_RUN_FOLDERS:
        raise SpecError(f"replay: {run_dir} is not a run folder but {NOT_RUN_FOLDERS[kind]}; replay one of the run folders "
                        f"written by python -m hzd_mj.run instead{OTHER_RUNS.get(kind, '')}")
    robot = (run_dir / "robot_run.xml").is_file()  # a described robot's run: its MJCF, its walk's MuJoCo states at every tick
    xml, npz = run_dir / ("robot_run.xml" if robot else "biped3_run.xml"), run_dir / "trajectory_mujoco.npz"
    for path in (xml, npz):
        if not path.is_file():
            raise SpecError(f"replay: {path} not found; the run did not walk in MuJoCo (run it without --no-mujoco)")
    try:
        model = mujoco.MjModel.from_xml_string(read_regular_file(xml).decode("utf-8"))
    except (ValueError, UnicodeDecodeError) as err:
        raise SpecError(f"replay: {xml} does not load in MuJoCo {mujoco.__version__} ({str(err).splitlines()[0]})") from None
    try:
        with np.load(npz, allow_pickle=False) as z:
            t, qpos, qvel, stance = z["t"], z["qpos"], z["qvel"], z["stance"]
    except (OSError, ValueError, KeyError) as err:
        raise SpecError(f"replay: {npz} is not a trajectory hzd_mj wrote ({str(err).splitlines()[0]})") from None
    if qpos.ndim != 2 or qpos.shape[1] != model.nq or qvel.shape != (len(qpos), model.nv) or len(t) != len(qpos) or not len(t):
        raise SpecError(f"replay: {npz} does not match {xml.name} (qpos {qpos.shape}, model nq = {model.nq})")
    return Replay(model, mujoco.MjData(model), t, qpos, qvel, int(np.count_nonzero(np.diff(stance))))


def _play(replay: Replay, sync, running, speed: float, loop: bool) -> None:
    """Show the frames at ``speed`` times real time through ``sync()`` while ``running()``."""
    while running():
        start = time.perf_counter()
        k = 0
        while running() and k < replay.frames - 1:
            k = replay.frame_at((time.perf_counter() - start) * speed)
            replay.show(k)
            sync()
            time.sleep(1.0 / 60.0)
        if not loop:
            while running():  # hold the last frame until the viewer is closed
                sync()
                time.sleep(0.1)
            return


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _native(replay: Replay, speed: float, loop: bool) -> None:
    import mujoco.viewer

    with mujoco.viewer.launch_passive(replay.model, replay.data) as viewer:
        _play(replay, viewer.sync, viewer.is_running, speed, loop)


TERMINAL_CODES = re.compile(r"\x1b\][^\x07\x1b]*(?:\x07|\x1b\\)|\x1b\[[0-?]*[ -/]*[@-~]")
"""Terminal escape sequences: OSC (MuJoCo's banner wraps its URL in an OSC 8 hyperlink) and CSI
(colours, cursor moves)."""


class PlainText(io.TextIOBase):
    """A text stream that writes to ``stream`` with TERMINAL_CODES removed: what a log file or a
    pipe gets instead of raw escape codes. Each write must hold whole sequences (print does)."""

    def __init__(self, stream):
        self.stream = stream

    def writable(self) -> bool:
        """Always True (a stream to write to)."""
        return True

    def write(self, text: str) -> int:
        """Write ``text`` without its TERMINAL_CODES; return its length as given."""
        self.stream.write(TERMINAL_CODES.sub("", text))
        return len(text)

    def flush(self) -> None:
        """Flush ``stream``."""
        self.stream.flush()


CAMERA_AZIMUTH, CAMERA_ELEVATION, CAMERA_DISTANCE = 90.0, -10.0, 3.0
"""The web viewer's camera [deg, deg, m]: from the side (the walk runs along +x, the camera looks
along +y), slightly down, the whole biped in view; the browser can still turn and zoom it."""


def follow_camera_plugin(joint: str = "root_x"):
    """A Studio viewer plugin that, whenever a model loads, makes the viewer's camera a tracking
    camera on the body that holds ``joint`` (the biped's planar root): its subtree's centre of
    mass, the whole biped, stays in the middle of the view as it walks. Without it the camera
    stays where the model's free camera starts, at the origin, and the walk leaves the view
    within a few steps (a browser that connects later sees the floor only)."""
    import mujoco
    from mujoco.studio import messages, plugin, ux

    def on_post_model(self, event) -> None:
        model, camera = event.model, self.viewer.camera
        try:
            body = int(model.jnt_bodyid[model.joint(joint).id])
        except KeyError:
            return  # not the biped: leave the camera to the viewer
        camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        camera.trackbodyid, camera.fixedcamid = body, -1
        camera.azimuth, camera.elevation, camera.distance = CAMERA_AZIMUTH, CAMERA_ELEVATION, CAMERA_DISTANCE
        self.viewer.camera_index = ux.TRACKING_CAMERA_IDX

    # the handler's message type, as an object: a string annotation would be resolved in this
    # module's globals, where messages is not imported (mujoco is imported on first use)
    on_post_model.__annotations__ = {"event": messages.PostModelEvent, "return": None}
    return type("FollowTheBiped", (plugin.ViewerPlugin,), {"on_post_model": messages.handler(on_post_model)})()


def _web(replay: Replay, port: int, speed: float, loop: bool) -> None:
    """Serve the replay in MuJoCo Studio's WebViewer: the model once (/model), then every shown
    frame's state (/state, 60 Hz, latest wins) that the browser's WebAssembly client renders.
    Where stdout is not a terminal, MuJoCo's banner is written without its escape codes."""
    try:
        from mujoco.studio import launch_passive, viewer_protocol
    except ImportError as err:
        raise SpecError(f"replay --web: this MuJoCo has no Studio web viewer ({err}); it ships with MuJoCo 4") from None
    import dataclasses

    if "private" not in {f.name for f in dataclasses.fields(viewer_protocol.ViewerConfig)}:
        # MuJoCo 4.0's web viewer has no private mode: it would serve to every network interface
        raise SpecError(f"replay --web: MuJoCo {versions.installed_mujoco()}'s web viewer cannot be limited to this machine (no private mode; "
                        "it came with 4.1): use MuJoCo >= 4.1 for --web, or replay --check / the native window")
    config = viewer_protocol.ViewerConfig(title="hzd_mj replay", gfx="web", http_port=port, private=True)
    out = contextlib.nullcontext() if sys.stdout.isatty() else contextlib.redirect_stdout(PlainText(sys.stdout))
    with out, launch_passive.launch(config, plugins=[follow_camera_plugin()]) as handle:
        _play(replay, lambda: handle.sync(replay.model, replay.data), handle.is_running, speed, loop)


def main(argv: list[str] | None = None) -> int:
    """``python -m hzd_mj.replay``: ``argv`` (None: sys.argv[1:]) to the exit code (the module's
    docstring lists them)."""
    from .. import cli

    parser = cli.OneLineParser(prog="python -m hzd_mj.replay", description=__doc__, usage=cli.SUPPRESS_USAGE,
                               formatter_class=cli.RawDescription)
    parser.add_argument("run_dir", help="run folder written by python -m hzd_mj.run (with its MuJoCo walk)")
    parser.add_argument("--web", action="store_true", help="serve MuJoCo Studio's WebViewer instead of a native window")
    parser.add_argument("--port", type=int, default=0, help="--web: HTTP port (default: the first free one >= 8080)")
    parser.add_argument("--speed", type=float, default=1.0, help="playback speed, times real time (default 1)")
    parser.add_argument("--loop", action="store_true", help="play the walk again and again")
    parser.add_argument("--check", action="store_true", help="no viewer: load and step every frame headless")
    args = parser.parse_args(argv)

    def body(stage) -> int:
        stage("replay")
        if not (args.speed > 0 and np.isfinite(args.speed)):
            raise SpecError(f"--speed: must be a positive number, got {args.speed!r}")
        if not 0 <= args.port <= 65535:
            raise SpecError(f"--port: must be in 0..65535, got {args.port}")
        replay = load_replay(args.run_dir)
        if args.check:
            for k in range(replay.frames):
                replay.show(k)
            print(f"{replay.frames} frames, {float(replay.t[-1]):.3f} s simulated, {replay.strikes} footstrikes: "
                  f"model and trajectory load and step")
            return 0
        if not args.web and not _has_display():
            raise SpecError("replay: no display here for the native viewer; use --web (then open the URL it prints in a browser)")
        print(f"replaying {replay.frames} frames ({float(replay.t[-1]):.3f} s simulated) at {args.speed:g}x; "
              + ("stop with Ctrl-C" if args.web else "close the viewer to stop"), flush=True)
        if args.web:
            _web(replay, args.port, args.speed, args.loop)
        else:
            _native(replay, args.speed, args.loop)
        return 0

    return cli.guarded("replay", body, "interrupted")


if __name__ == "__main__":
    raise SystemExit(main())

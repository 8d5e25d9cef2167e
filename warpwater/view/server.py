"""The viewer page: a viser server (three.js in the browser, served from this process) showing
water meshes, floating bodies, scenery and the stage's camera, with playback controls.

viser (https://viser.studio) is chosen because it is a maintained, pip-installable Python
server whose web client is bundled in its wheel (no network at run time, no Node), it sends
numpy geometry over one websocket and replaces superseded updates of a scene node in its
outgoing queue, and it is what
robotics and neural-rendering projects already use. The page serves its client build and the
scene sent over the websocket: no files of this machine (viser's HTTP handler serves only its
own ``client/build`` folder and refuses ``..``).

A water mesh goes to the browser as a GLB (:mod:`.glb`: points, normals, foam colours),
replaced every frame; bodies move by their node poses; scenery is sent once.
"""

from __future__ import annotations

import contextlib
import io
import math
import threading
import time

import numpy as np

from ..core import WarpwaterError
from .glb import GlbMesh
from .water_mesh import WaterShader

MAX_FPS = 30.0
"""Most frames a second the player sends (viser coalesces superseded updates only in the
server's queue; :meth:`ViewServer.sync` paces the frames to the slowest page)."""


def srgb8(color) -> tuple[int, int, int]:
    """8-bit sRGB of a linear RGB colour in [0, 1] (IEC 61966-2-1 transfer curve)."""
    c = np.clip(np.asarray(color, np.float64), 0.0, 1.0)
    s = np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1.0 / 2.4) - 0.055)
    return tuple(int(round(v * 255.0)) for v in s)


def _wxyz(q_xyzw) -> tuple[float, float, float, float]:
    x, y, z, w = (float(v) for v in q_xyzw)
    return (w, x, y, z)


class ViewServer:
    """A viser server with the static part of a scene (``source``: a
    :class:`~warpwater.view.stage_stream.StageStream` or a live source with the same ``water``,
    ``bodies``, ``scenery`` and ``camera``) and :meth:`show` for each frame."""

    def __init__(self, source, host: str = "127.0.0.1", port: int = 8080, device="cpu", title: str = "warpwater"):
        import viser

        self.source = source
        with contextlib.redirect_stdout(io.StringIO()):  # viser's banner: the command prints its own line
            self.server = viser.ViserServer(host=host, port=port, label=title, verbose=False)
        self.host, self.port = host, int(self.server.get_port())
        self.server.scene.set_up_direction("+y")
        self.server.scene.configure_environment_map("sunset", environment_intensity=0.6)
        self._stop = threading.Event()
        self._thread = None
        self.error: Exception | None = None
        """What stopped the frame loop, if it failed (re-raised by :meth:`wait`)."""
        self.shaders = [WaterShader(w.count, w.local_to_world, device=device) for w in source.water]
        self.encoders = [GlbMesh(w.faces, roughness=0.12) for w in source.water]
        self.water_nodes = [None] * len(source.water)
        self.body_nodes = []
        self.frame_ms = float("nan")
        self.frames_sent = 0
        self.bytes_sent = 0
        self._add_static()

    # ------------------------------------------------------------------ static scene
    def _add_static(self):
        scene, src = self.server.scene, self.source
        self.scenery_nodes = [scene.add_mesh_simple(f"/scenery/m{i}", m.points, m.faces, color=srgb8(m.color),
                                                    side="double") for i, m in enumerate(src.scenery)]
        self.set_camera(src.camera)
        if getattr(src, "sun", None) is not None:
            d = -np.asarray(src.sun.direction, np.float64)
            d /= max(np.linalg.norm(d), 1e-12)
            # a three.js directional light shines from its position towards its parent's origin
            scene.add_light_directional("/sun", color=srgb8(getattr(src.sun, "color", (1.0, 1.0, 1.0))),
                                        intensity=2.0, position=tuple(float(v) for v in 100.0 * d))
        self.add_bodies(src.bodies)

    def add_bodies(self, bodies):
        """Add body nodes for ``bodies`` (:class:`BodyView`) after those already shown."""
        for b in bodies:
            k = len(self.body_nodes)
            self.body_nodes.append(self.server.scene.add_mesh_simple(
                f"/bodies/b{k}", b.points, b.faces, color=srgb8(b.color), flat_shading=True))

    def set_camera(self, cam):
        """The page's start view: the stage's camera (eye, target, up, vertical field of view
        2 atan(v_ap / (2 f))), or without one a view across the first water body."""
        ic = self.server.initial_camera
        if cam is None:  # from the near edge of the first water's footprint, 0.3 of its depth up
            x0, x1, z0, z1 = self.source.scene.water[0].footprint()
            cx, cz, span = 0.5 * (x0 + x1), 0.5 * (z0 + z1), max(x1 - x0, z1 - z0, 1e-3)
            ic.position, ic.look_at = (cx, 0.3 * span, z0 - 0.2 * span), (cx, 0.0, cz)
            ic.up, ic.far = (0.0, 1.0, 0.0), 20.0 * span
            return
        ic.position = tuple(float(v) for v in cam.position)
        ic.look_at = tuple(float(v) for v in cam.target)
        ic.up = tuple(float(v) for v in cam.up)
        ic.fov = 2.0 * math.atan(0.5 * float(cam.vertical_aperture) / float(cam.focal_length))
        near, far = cam.clipping_range
        ic.near, ic.far = max(float(near), 0.01), min(float(far), 20000.0)

    # ------------------------------------------------------------------ per frame
    def show(self, frame) -> float:
        """Send ``frame`` (:class:`~warpwater.view.stage_stream.Frame`); returns the seconds this
        process spent on it (shading, encoding, queueing)."""
        t0 = time.perf_counter()
        scene = self.server.scene
        with self.server.atomic():
            for i, (p, n, f) in enumerate(frame.water):
                pts, nrm, col = self.shaders[i].shade(p, n, f)
                glb = self.encoders[i].encode(pts, nrm, col, bounds=self.shaders[i].bounds)
                self.bytes_sent += len(glb)
                if self.water_nodes[i] is None:
                    self.water_nodes[i] = scene.add_glb(f"/water/w{i}", glb, cast_shadow=False)
                else:
                    self.water_nodes[i].glb_data = glb
            for node, pose in zip(self.body_nodes, frame.body_poses):
                node.position = tuple(float(v) for v in pose[:3])
                node.wxyz = _wxyz(pose[3:7])
            for i, points in getattr(frame, "scenery", ()):
                self.scenery_nodes[i].vertices = points
        self.frames_sent += 1
        return time.perf_counter() - t0

    def sync(self, timeout: float = 2.0) -> None:
        """Wait until every connected page has handled what was sent so far (at most ``timeout``
        seconds a page): a localStorage read is a round trip the page answers in order, after
        the frame before it. So a page gets the next frame when it is ready for it, and a slow
        page (a software-GL browser) is sent fewer frames instead of queueing them."""
        for client in list(self.server.get_clients().values()):
            try:
                client.local_storage.get_item("warpwater-frame", timeout=timeout)
            except (TimeoutError, RuntimeError):
                pass  # gone, or not answering: do not hold the others

    # ------------------------------------------------------------------ running
    def start(self, loop) -> None:
        """Run ``loop(stop_event)`` on a background thread (the player or the live simulation)."""
        def run():
            try:
                loop(self._stop)
            except Exception as exc:  # noqa: BLE001 (the command fails with it: wait() raises it)
                self.error = exc
                self._stop.set()

        self._thread = threading.Thread(target=run, name="warpwater-view", daemon=True)
        self._thread.start()

    def wait(self) -> None:
        """Block until Ctrl-C / SIGTERM (raised here as usual) or the frame loop stops; an error in
        the frame loop is raised here (the command then exits non-zero, naming it)."""
        while not self._stop.wait(0.2):
            pass
        if self.error is not None:
            if isinstance(self.error, WarpwaterError):
                raise self.error
            raise RuntimeError(f"the frame loop stopped: {type(self.error).__name__}: {self.error}") from self.error

    def stop(self) -> None:
        """Stop the frame loop and the server (quietly)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        with contextlib.redirect_stdout(io.StringIO()):
            self.server.stop()


class Player:
    """Playback of a seekable source (a :class:`StageStream`): play/pause, a time slider, a
    speed slider and the frame's server time on the page."""

    def __init__(self, view: ViewServer, playing: bool = True):
        src, gui = view.source, view.server.gui
        self.view, self.src = view, src
        self.t = src.start
        with gui.add_folder("Playback"):
            self.play = gui.add_checkbox("Play", playing)
            self.slider = gui.add_slider("Time [s]", min=float(src.start), max=float(max(src.end, src.start + 1e-6)),
                                         step=float(src.frame_step) / 4.0, initial_value=float(src.start))
            self.speed = gui.add_slider("Speed", min=0.05, max=4.0, step=0.05, initial_value=1.0)
            self.info = gui.add_text("Frame", "", disabled=True)
        self._seek = None

        @self.slider.on_update
        def _(event):
            if event.client is not None:  # the user moved it (our own updates have no client)
                self._seek = float(self.slider.value)

    def loop(self, stop: threading.Event) -> None:
        src, view = self.src, self.view
        shown, last = None, time.perf_counter()
        span = src.end - src.start
        while not stop.is_set():
            now = time.perf_counter()
            dt, last = now - last, now
            if self._seek is not None:
                self.t, self._seek = self._seek, None
            elif self.play.value and span > 0:  # loops, holding the last frame for one frame step
                period = span + src.frame_step
                self.t = src.start + (self.t + dt * float(self.speed.value) - src.start) % period
            t = min(self.t, src.end)
            if t != shown:
                t_read = time.perf_counter()
                frame = src.frame(t)
                read = time.perf_counter() - t_read
                sent = view.show(frame)
                view.sync()
                shown = t
                view.frame_ms = 1e3 * (read + sent)
                self.slider.value = float(t)
                self.info.value = (f"t = {t:.3f} s, frame {t * src.tcps:.2f}: read {1e3 * read:.1f} ms"
                                   f" + send {1e3 * sent:.1f} ms")
            stop.wait(max(0.0, 1.0 / MAX_FPS - (time.perf_counter() - now)))

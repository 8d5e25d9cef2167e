"""``warpwater view SCENE --live``: the scene simulated as it is watched.

:class:`LiveSource` advances what ``warpwater simulate`` advances, one frame of dt = 1/fps at a
time (the scene's frame rate): the dynamic layers' sources and coupled bodies
(:class:`warpwater.scene_dynamic.SceneDriver`), every water surface at t, then the floating
bodies by one solver step on the same wave models. :class:`LiveControls` runs it on the page's
clock (time scale s: a frame is due every dt / s seconds of wall time; a slower simulation
simply runs as fast as it can) and offers a few controls: run / pause, time scale, the wind
speed, choppiness or steepness of water whose authored attributes have them (the model is
rebuilt from the stage's attributes with the new value), and "drop a crate" (a 0.8 m box of
500 kg/m^3 let go 3 m above the water in front of the camera).
"""

from __future__ import annotations

import dataclasses
import os
import queue
import threading
import time

import numpy as np

from ..core import WarpwaterError, resolve_device
from .stage_stream import BodyView, Frame, WaterView, body_views, scenery_views

TUNABLE = {"wind_speed": ("Wind speed [m/s]", 0.5, 30.0, 0.5), "choppiness": ("Choppiness", 0.0, 2.0, 0.05),
           "steepness": ("Steepness", 0.0, 1.0, 0.05)}
"""Authored water attributes live mode offers as sliders: label, min, max, step."""
CRATE = dict(shape="box", density=500.0, half_extents=(0.4, 0.4, 0.4), color=(0.6, 0.42, 0.22))


class LiveSource:
    """A scene stepping frame by frame on ``device`` (see the module docstring).

    Args:
        scene: a :class:`warpwater.scene.Scene`.
        water_data: the stage's :class:`warpwater.io.WaterPrimData` per water body (their
            authored attributes, for the sliders), or None.
        stage_dir: the stage's folder (relative file attributes).
    """

    def __init__(self, scene, device=None, water_data=None, stage_dir: str | None = None):
        from pxr import Usd

        from ..scene import _check_fps
        from ..scene_bodies import _body_groups
        from ..scene_dynamic import SceneDriver

        if not scene.water:
            raise WarpwaterError("the scene has no water body to simulate")
        self.device = resolve_device(device)
        self.scene, self.water_data, self.stage_dir = scene, water_data, stage_dir
        self.fps = _check_fps(scene, None)
        self.dt = 1.0 / self.fps
        self.driver = SceneDriver(scene, self.fps)
        self.surfaces = [b.surface(self.device) for b in scene.water]
        self.water = [WaterView(b.prim_path, s.faces_numpy().astype(np.uint32), s.vertex_count, b.local_to_world,
                                has_normals=s.normals is not None, has_foam=s.foam is not None)
                      for b, s in zip(scene.water, self.surfaces)]
        self.groups = [(g, 0) for g in _body_groups(scene, self.fps, self.device)]
        self.driver.start([g for g, _ in self.groups], 0.0, self.device, Usd.Stage.CreateInMemory())
        self.bodies: list[BodyView] = body_views(scene.bodies)
        self.scenery = scenery_views(scene.meshes)
        self.camera, self.sun = scene.camera, scene.sun
        self.t, self.f = 0.0, 0
        self.shown_t = 0.0  # the time the surfaces are at (the step before self.t)
        self.poses = np.array([[*b.position, *b.orientation] for b in scene.bodies], np.float64).reshape(-1, 7)
        self.dropped = 0

    @classmethod
    def from_usd(cls, path, water_prim=None, resolution=None, device=None) -> "LiveSource":
        from ..io import read_scene
        from ..scene import load_scene, with_overrides

        scene = with_overrides(load_scene(path, water_prim=water_prim), resolution=resolution)
        data = read_scene(path, water_prim=water_prim)
        return cls(scene, device=device, water_data=data.water,
                   stage_dir=os.path.dirname(os.path.abspath(os.fspath(path))))

    # ------------------------------------------------------------------ stepping
    def _read_poses(self):
        from ..io.usd_physics import shape_frame_poses

        for g, offset in self.groups:
            idx = g.indices + offset
            self.poses[idx] = shape_frame_poses(g.s0.body_q.numpy(), g.model.body_com_offset)

    def step(self) -> None:
        """Advance one frame: the water to t, then the bodies from t to t + dt."""
        self.driver.frame(self.f, self.t)
        for surf in self.surfaces:
            surf.update(self.t)
        self.shown_t = self.t
        self._read_poses()
        for g, _ in self.groups:
            g.step(self.dt, self.t)
        self.f += 1
        self.t = self.f * self.dt

    def frame(self) -> Frame:
        """The water (device arrays, overwritten by the next step), the body poses and the moving
        scenery (a followed boat's hull: its points carried by its prim's frame M(t), p M) now."""
        scenery = []
        paths = [m.path for m in self.scene.meshes]
        for path, track, points, _ in self.driver.moving:
            m = track.frame_matrix(self.shown_t)
            scenery.append((paths.index(path), (points @ m[:3, :3] + m[3, :3]).astype(np.float32)))
        return Frame(self.shown_t, [(s.points, s.normals, s.foam) for s in self.surfaces], self.poses.copy(),
                     scenery)

    # ------------------------------------------------------------------ controls
    def tunables(self) -> list[tuple[int, str, float]]:
        """(water index, attribute name, value) of the authored attributes in :data:`TUNABLE`
        (scalars, on water without a dynamic layer)."""
        from ..scene_dynamic import dynamic_layer

        out = []
        for i, data in enumerate(self.water_data or []):
            if i >= len(self.scene.water) or dynamic_layer(self.scene.water[i].model)[0] is not None:
                continue
            for key, value in data.attributes.items():
                if key.rsplit(":", 1)[-1] in TUNABLE and np.ndim(value) == 0:
                    out.append((i, key, float(value)))
        return out

    def set_attribute(self, i: int, key: str, value: float) -> None:
        """Rebuild water ``i``'s model with ``key`` = ``value`` (its surface and the water its
        bodies float on)."""
        from ..bodies.integrator import WATER_OUTPUTS
        from ..scene import water_body_from_data

        data = self.water_data[i]
        data = dataclasses.replace(data, attributes=dict(data.attributes, **{key: float(value)}))
        old = self.scene.water[i]
        new = water_body_from_data(data, self.stage_dir)
        new = dataclasses.replace(new, size=old.size, resolution=old.resolution, center=old.center)
        surf = new.surface(self.device)
        if surf.vertex_count != self.surfaces[i].vertex_count:
            raise WarpwaterError(f"water {old.prim_path}: the rebuilt surface changed its vertex count")
        self.water_data[i], self.scene.water[i], self.surfaces[i] = data, new, surf
        surf.update(self.shown_t)
        for g, _ in self.groups:
            if g.water_index == i and not g.coupled:
                g.water = new.body_water_model()
                g.water.require(WATER_OUTPUTS)

    def drop_crate(self, position) -> BodyView:
        """Add a crate at world ``position`` (it falls onto the water); returns its view."""
        from ..bodies.spec import BodySpec
        from ..scene_bodies import _body_groups

        self.dropped += 1
        spec = BodySpec(**CRATE, position=tuple(float(v) for v in position), name=f"Dropped{self.dropped}")
        sub = dataclasses.replace(self.scene, bodies=[spec])
        groups = _body_groups(sub, self.fps, self.device)
        offset = self.poses.shape[0]
        self.groups.extend((g, offset) for g in groups)
        self.poses = np.concatenate([self.poses, [[*spec.position, *spec.orientation]]])
        view = body_views([spec])[0]
        self.bodies.append(view)
        return view

    def drop_point(self) -> tuple[float, float, float]:
        """3 m above the water 12 m in front of the stage camera (or above the first water's centre)."""
        cam = self.camera
        if cam is None:
            c = self.scene.water[0].world_rest_points().mean(axis=0)
            return (float(c[0]), float(c[1]) + 3.0, float(c[2]))
        p, tgt = np.asarray(cam.position, np.float64), np.asarray(cam.target, np.float64)
        d = tgt - p
        d[1] = 0.0
        d /= max(np.linalg.norm(d), 1e-9)
        x = p + 12.0 * d
        level = float(self.scene.water[0].world_rest_points()[:, 1].mean())
        return (float(x[0]), level + 3.0, float(x[2]))


class LiveControls:
    """The page's controls of a :class:`LiveSource` and the loop that steps and sends it."""

    def __init__(self, view, playing: bool = True, raytrace: bool = False, raytrace_size=(320, 180)):
        src, gui = view.source, view.server.gui
        self.view, self.src = view, src
        self.actions: queue.Queue = queue.Queue()
        with gui.add_folder("Simulation"):
            self.run = gui.add_checkbox("Run", playing)
            self.scale = gui.add_slider("Time scale", min=0.05, max=4.0, step=0.05, initial_value=1.0)
            for i, key, value in src.tunables():
                label, lo, hi, step = TUNABLE[key.rsplit(":", 1)[-1]]
                slider = gui.add_slider(label if ":" not in key else f"{label} ({key.rsplit(':', 1)[0]})",
                                        min=lo, max=hi, step=step, initial_value=min(max(value, lo), hi))
                slider.on_update(self._setter(i, key, slider))
            drop = gui.add_button("Drop a crate")
            drop.on_click(lambda _: self.actions.put(("drop",)))
            self.info = gui.add_text("Frame", "", disabled=True)
        self.raytrace = None
        if raytrace:
            if not resolve_device(src.device).is_cuda:
                import sys

                print("warpwater view: note: --raytrace needs a CUDA device (--device cuda:0); the ray-traced "
                      "image is off", file=sys.stderr)
            else:
                from .raytrace_panel import RayTracedView

                w, h = raytrace_size
                self.raytrace = RayTracedView(src.scene, w, h, device=src.device)
                with gui.add_folder("Ray traced"):
                    self.rt_on = gui.add_checkbox("Show", True)
                    self.rt_image = gui.add_image(np.zeros((h, w, 3), np.uint8), label="ray traced", format="jpeg")
                    self.rt_info = gui.add_text("Render", "", disabled=True)
        self.last_sim_ms = self.last_send_ms = float("nan")

    def _setter(self, i, key, slider):
        def cb(event):
            if event.client is not None:
                self.actions.put(("set", i, key, float(slider.value)))
        return cb

    def _apply(self) -> None:
        while True:
            try:
                action = self.actions.get_nowait()
            except queue.Empty:
                return
            if action[0] == "drop":
                self.view.add_bodies([self.src.drop_crate(self.src.drop_point())])
            elif action[0] == "set":
                self.src.set_attribute(*action[1:])

    def _camera(self):
        from .raytrace_panel import camera_spec_from_view

        clients = list(self.view.server.get_clients().values())
        if not clients:
            return None
        cam = clients[0].camera
        r = self.raytrace
        return camera_spec_from_view(cam.position, cam.look_at, cam.up_direction, cam.fov, r.width / r.height,
                                     base=self.src.camera)

    def loop(self, stop: threading.Event) -> None:
        src, view = self.src, self.view
        due, last, sent_once = 0.0, time.perf_counter(), False
        while not stop.is_set():
            now = time.perf_counter()
            dt, last = now - last, now
            self._apply()
            if self.run.value:
                due = min(due + dt * float(self.scale.value), 3.0 * src.dt)  # no catch-up bursts
            if due >= src.dt or not sent_once:
                t0 = time.perf_counter()
                if due >= src.dt:
                    src.step()
                    due -= src.dt
                sim = time.perf_counter() - t0
                send = view.show(src.frame())
                view.sync()
                sent_once = True
                self.last_sim_ms, self.last_send_ms = 1e3 * sim, 1e3 * send
                view.frame_ms = self.last_sim_ms + self.last_send_ms
                self.info.value = f"t = {src.shown_t:.2f} s: sim {1e3 * sim:.1f} ms + transfer {1e3 * send:.1f} ms"
                if self.raytrace is not None and self.rt_on.value:
                    t1 = time.perf_counter()
                    self.rt_image.image = self.raytrace.image(src.shown_t, self._camera())
                    self.rt_info.value = f"{1e3 * (time.perf_counter() - t1):.1f} ms a frame"
            else:
                stop.wait(min(0.005, src.dt - due))

"""Dynamic wave layers in a scene: USD-authored sources, impulses, a follow target and two-way
coupled floating bodies, driven once per layer step by :func:`warpwater.scene.simulate` (issue 17,
point 5; docs/dynamic_waves.md, "USD and the command line").

A water body whose model is ``dynamic`` (or ``layered`` with a ``dynamic`` layer) gets a
:class:`DynamicDriver` when something acts on its layer: moving sources (``io/usd_sources.py``),
impulses, a follow target, or floating bodies over it. The frame time 1/fps must then be a whole
number k of layer steps (dt = 1 / (fps k)), checked before any work. Each layer step, at the state
time t_n:

    1. impulses whose time is <= t_n that were not yet added (``add_impulse``, height);
    2. every moving source: its spread moved from p(t_n) to p(t_n+1) (``PathSource.move``);
    3. bodies over the water: ``CoupledStep.step(s_n, s_n+1, dt, t_n)`` (bodies feel base + layer at
       t_n, radiate their displaced-volume change, the layer steps once; strength, spread and hull
       foam from the water prim's ``warpwater:coupling_*``); without bodies ``layer.step(1)``;
    4. follow: ``layer.recenter`` on the target's (x, z) at t_n+1 + follow_offset (whole cells).

The layer object is the one the surface samples (and the bodies' water holds), so the surface's
``update(t)`` after :meth:`DynamicDriver.advance_to` (t) takes no further step and writes the maps
at t: the layer is stepped exactly once per layer dt, by the driver. After the last frame
:meth:`DynamicDriver.finish` resets the layer (still water, its first centre, no time), so the same
scene simulates again with the same result.

Hooks: ``load_scene`` calls :func:`attach_dynamic` (inputs off the stage; a simulated stage's
written dynamic frames, which the renderer plays back); ``simulate`` uses a :class:`SceneDriver`
(the dt check before any work, the drivers per frame, the moving meshes' points, the reset).
"""

from __future__ import annotations

import math
import os

import numpy as np

from .core import WarpwaterError

STEP_TOLERANCE = 1e-6
"""1/fps / dt must be a whole number to this fraction."""


def dynamic_layer(model):
    """(the DynamicWaves layer of ``model``, its dt attribute name) or (None, None)."""
    from .waves.base import LayeredWaves
    from .waves.dynamic import DynamicWaves

    if isinstance(model, DynamicWaves):
        return model, "warpwater:dt"
    if isinstance(model, LayeredWaves):
        for layer in model.layers:
            if isinstance(layer, DynamicWaves):
                return layer, f"warpwater:{layer.model_name}:dt"
    return None, None


def attach_inputs(stage, units, water_bodies) -> None:
    """Read the follow relationships and moving sources off ``stage`` onto the water bodies with
    a dynamic layer (``WaterBody.inputs``): a source goes to the only such body, else to the one
    whose footprint holds its position at t = 0; a source over none is refused. A source with hull
    foam (``source_foam``, or the water's ``coupling_hull_foam``) gives its layer a foam map
    (``enable_foam`` defaults) if it has none."""
    from .io.usd_sources import WaterInputs, read_follow, read_sources

    from .io.usd_sources import FOLLOW_RELATIONSHIP

    dynamic = []
    for body in water_bodies:
        layer, _ = dynamic_layer(body.model)
        if layer is None:
            prim = stage.GetPrimAtPath(body.prim_path)
            if prim and (prim.GetRelationship(FOLLOW_RELATIONSHIP) or prim.HasAttribute(FOLLOW_RELATIONSHIP)):
                raise WarpwaterError(f"water prim {body.prim_path}: {FOLLOW_RELATIONSHIP} moves a dynamic layer's grid; "
                                     f"it needs warpwater:model = 'dynamic' (or 'layered' with a 'dynamic' layer), "
                                     f"not {body.model_name!r}")
            continue
        if body.inputs is None:
            body.inputs = WaterInputs()
        body.inputs.follow = read_follow(stage, body.prim_path, units)
        dynamic.append(body)
    for src in read_sources(stage, units):
        where = f"USD prim {src.prim_path}: warpwater:source_volume"
        if not dynamic:
            raise WarpwaterError(f"{where}: a moving source needs a water prim with a dynamic layer "
                                 "(warpwater:model = 'dynamic', or 'layered' with a 'dynamic' layer); the stage has none")
        target = dynamic[0]
        if len(dynamic) > 1:
            x, z = src.track(0.0)
            inside = [b for b in dynamic if (fp := b.footprint())[0] <= x <= fp[1] and fp[2] <= z <= fp[3]]
            if not inside:
                raise WarpwaterError(f"{where}: the source at (x, z) = ({x:g}, {z:g}) m at t = 0 is over none of the "
                                     f"dynamic water prims ({', '.join(b.prim_path for b in dynamic)})")
            target = inside[0]
        layer, _ = dynamic_layer(target.model)
        if src.foam > 0.0 and layer.foam is None:
            layer.enable_foam()
        target.inputs.sources.append(src)
    for body in dynamic:  # bodies' hull foam needs a foam map too
        layer, _ = dynamic_layer(body.model)
        if body.inputs.coupling.get("hull_foam", 0.0) > 0.0 and layer.foam is None:
            layer.enable_foam()


def attach_frames(stage, path, water_bodies) -> None:
    """For each water body with a dynamic layer whose prim is a Mesh with two or more time samples
    of points (a simulated stage), read them (``WaterBody.frames``): the renderer plays them back
    (``render/water_playback.py``), since the model attributes alone do not reproduce what drove
    the layer."""
    from pxr import UsdGeom

    from .io.usd_frames import read_water_frames

    for body in water_bodies:
        if dynamic_layer(body.model)[0] is None and getattr(body, "foam_sim", None) is None:  # foam field: issue 21
            continue
        prim = stage.GetPrimAtPath(body.prim_path)
        if prim and prim.IsA(UsdGeom.Mesh) and UsdGeom.Mesh(prim).GetPointsAttr().GetNumTimeSamples() >= 2:
            body.frames = read_water_frames(path, water_prim=body.prim_path)


def layer_steps_per_frame(dt: float, fps: float, name: str, where: str) -> int:
    """k = (1/fps) / dt, refused unless a whole number >= 1 (the allowed dt listed)."""
    k = (1.0 / fps) / dt
    n = int(round(k))
    if n < 1 or abs(k - n) > STEP_TOLERANCE * max(1.0, k):
        near = sorted({max(1, int(math.floor(k))), max(1, int(math.ceil(k)))})
        allowed = ", ".join(f"1/{fps * m:g} = {1.0 / (fps * m):.6g} s" for m in near)
        raise WarpwaterError(
            f"{where}: {name} = {dt:.6g} s does not divide the frame time 1/fps = {1.0 / fps:.6g} s (fps = {fps:g}) "
            f"into whole layer steps ({k:.6g}); the layer is stepped a whole number of times a frame, so {name} "
            f"must be 1 / (fps k) for an integer k >= 1, e.g. {allowed}")
    return n


def _needs_driver(body, has_bodies: bool) -> bool:
    inputs = body.inputs
    return has_bodies or (inputs is not None and (inputs.sources or inputs.impulses is not None
                                                  or inputs.follow is not None))


def check_frame_steps(scene, fps: float) -> None:
    """Refuse, before any work, a dynamic layer that will be driven but whose dt does not divide 1/fps."""
    from .scene import water_index_for

    floating = {water_index_for(scene, b.position) for b in scene.bodies}
    for i, body in enumerate(scene.water):
        layer, name = dynamic_layer(body.model)
        if layer is not None and _needs_driver(body, i in floating):
            layer_steps_per_frame(layer.dt, fps, name, f"water prim {body.prim_path}")


class DynamicDriver:
    """Steps one water body's dynamic layer with its sources, impulses, follow target and coupled
    bodies (module docstring)."""

    def __init__(self, body, group=None, t0: float = 0.0, device=None):
        from .bodies.wave_sources import CoupledStep
        from .waves.base import LayeredWaves
        from .waves.dynamic.path_source import PathSource

        self.body = body
        self.layer, self.dt_name = dynamic_layer(body.model)
        inputs = body.inputs
        layer = self.layer
        self._center0 = layer.center
        # the layer's first time (t0, or its start_time), on the simulation's device
        layer.update(t0 if layer.state_time is None else layer.state_time, device)
        self.sources = []
        for s in (inputs.sources if inputs is not None else []):
            ramp = max(1, int(round(s.ramp / layer.dt)))
            try:
                self.sources.append(PathSource(layer, s.track, s.volume, s.radius, ramp_steps=ramp,
                                               hull_foam=s.foam, name=f"USD prim {s.prim_path}"))
            except WarpwaterError as exc:
                raise WarpwaterError(f"USD prim {s.prim_path} (warpwater:source_radius / source_foam): {exc}") from None
        self.impulses = None if inputs is None else inputs.impulses
        self._next_impulse = 0
        self.follow = None if inputs is None else inputs.follow
        self.offset = np.zeros(2) if inputs is None else np.asarray(inputs.follow_offset, dtype=np.float64)
        self.group = group
        self.coupled = None
        if group is not None:
            water = group.water
            others = [w for w in (water.layers if isinstance(water, LayeredWaves) else [water]) if w is not layer]
            base = None if not others else others[0] if len(others) == 1 else LayeredWaves(others)
            try:
                self.coupled = CoupledStep(group.solver, group.model, layer, base=base,
                                           **({} if inputs is None else inputs.coupling))
            except WarpwaterError as exc:
                raise WarpwaterError(f"water prim {body.prim_path} ({self.dt_name}) and the bodies floating on it: "
                                     f"{exc}") from None
            group.coupled = True

    def start(self) -> None:
        """Centre the grid on the follow target and add the impulses already due."""
        self._recenter(self.layer.state_time)
        self._apply_due()

    def _recenter(self, t: float) -> None:
        if self.follow is not None:
            p = self.follow(t) + self.offset
            self.layer.recenter(p[0], p[1])

    def _apply_due(self) -> None:
        imp, layer = self.impulses, self.layer
        if imp is None:
            return
        t = layer.state_time + STEP_TOLERANCE * layer.dt
        while self._next_impulse < len(imp.times) and imp.times[self._next_impulse] <= t:
            k = self._next_impulse
            layer.add_impulse(float(imp.points[k, 0]), float(imp.points[k, 1]), float(imp.radii[k]),
                              float(imp.strengths[k]), "height")
            self._next_impulse += 1

    def step(self) -> None:
        """One layer step in the order of the module docstring."""
        layer = self.layer
        tn = layer.state_time
        for s in self.sources:
            s.move()
        if self.coupled is not None:
            g = self.group
            self.coupled.step(g.s0, g.s1, dt=layer.dt, t=tn)
            g.s0, g.s1 = g.s1, g.s0
        else:
            layer.step(1)
        self._recenter(layer.state_time)
        self._apply_due()

    def finish(self) -> None:
        """After the last frame: the layer back to still water at its first centre and no time
        (``reset``), so the scene simulates (or renders) again from its start."""
        self.layer.reset()
        self.layer.recenter(*self._center0)
        if self.coupled is not None:
            self.coupled.reset()
            self.group.coupled = False

    def advance_to(self, t: float) -> None:
        """Step until the layer's state is at ``layer.steps_at(t)``."""
        for _ in range(max(0, self.layer.steps_at(t) - self.layer.steps)):
            self.step()


def moving_meshes(scene) -> list:
    """(mesh path, PrimTrack, (V, 3) points, (4, 4) local_to_world) of the scenery meshes at or below
    a moving source's prim or a follow target (the boat's hull): :func:`write_mesh_frame` writes
    their motion into the output."""
    from .io.usd_sources import PrimTrack

    roots = {}
    for body in scene.water:
        inputs = body.inputs
        if inputs is None:
            continue
        for s in inputs.sources:
            roots[s.prim_path] = s.track
        if inputs.follow is not None:
            roots[inputs.follow.path] = inputs.follow
    out = []
    for mesh in scene.meshes:
        for root, track in roots.items():
            if mesh.path == root or mesh.path.startswith(root + "/"):
                out.append((mesh.path, PrimTrack(track.stage, mesh.path, track.units),
                            np.asarray(mesh.points, dtype=np.float64), np.asarray(mesh.local_to_world, dtype=np.float64)))
                break
    return out


def write_mesh_frame(stage, meshes, code: float, t: float) -> None:
    """Time-sample each moving mesh's points in the output ``stage`` at ``code``: its points carried
    by its frame M(t) in the source stage (USD's interpolation there), expressed in the frame M0 the
    output mesh was written with, p' = (p M(t) - t0) R0^-1 (row vectors; M0 = [R0 0; t0 1]), so a
    reader of point time samples (warpwater's renderer, any USD viewer) sees it move."""
    from pxr import UsdGeom, Vt

    for path, track, points, m0 in meshes:
        prim = stage.GetPrimAtPath(path)
        if not prim:
            continue
        m = track.frame_matrix(t)
        world = points @ m[:3, :3] + m[3, :3]
        local = np.ascontiguousarray((world - m0[3, :3]) @ np.linalg.inv(m0[:3, :3]), dtype=np.float32)
        mesh = UsdGeom.Mesh(prim)
        mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(local), float(code))
        mesh.GetExtentAttr().Set(Vt.Vec3fArray.FromNumpy(np.stack([local.min(0), local.max(0)])), float(code))


def attach_dynamic(stage, path, water_bodies) -> None:
    """``load_scene``'s hook: :func:`attach_inputs` and :func:`attach_frames`."""
    from .io.usd_stage import stage_units

    attach_inputs(stage, stage_units(stage, os.fspath(path)), water_bodies)
    attach_frames(stage, path, water_bodies)


class SceneDriver:
    """``simulate``'s hook: checks 1/fps against every driven layer's dt at construction (before
    any work), then per frame advances the :class:`DynamicDriver` s to t and writes the moving
    meshes' points; :meth:`finish` resets the layers."""

    def __init__(self, scene, fps: float):
        check_frame_steps(scene, fps)
        self.scene, self.drivers, self.moving, self.stage = scene, [], [], None

    def start(self, groups, t0: float, device, stage) -> None:
        self.drivers = dynamic_drivers(self.scene, groups, t0, device)
        self.moving, self.stage = moving_meshes(self.scene), stage

    def frame(self, f: int, t: float) -> None:
        for d in self.drivers:
            d.advance_to(t)
        write_mesh_frame(self.stage, self.moving, float(f), t)

    def finish(self) -> None:
        for d in self.drivers:
            d.finish()


def dynamic_drivers(scene, groups, t0: float, device=None) -> list[DynamicDriver]:
    """A started :class:`DynamicDriver` for every water body whose dynamic layer is acted on; the
    body group floating on it (if any) is coupled (its ``step`` then does nothing)."""
    by_water = {}
    for g in groups:
        if g.water is not None and g.water_index is not None:
            by_water[g.water_index] = g
    drivers = []
    for i, body in enumerate(scene.water):
        layer, _ = dynamic_layer(body.model)
        group = by_water.get(i)
        if layer is None or not _needs_driver(body, group is not None):
            continue
        d = DynamicDriver(body, group, t0, device)
        d.start()
        drivers.append(d)
    return drivers

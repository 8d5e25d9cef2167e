"""Scenes: what is simulated (water bodies, floating rigid bodies, camera, sun), the built-in
default scene, and the simulation loop that writes an animated USD stage.

A :class:`Scene` is plain data. :func:`load_scene` reads one from a USD stage (see
docs/usd-schema.md; floating bodies through the UsdPhysics schema, ``warpwater.io.usd_physics``);
:func:`simulate` advances every water surface frame by frame on the device, steps the floating
bodies on the same wave models between frames, and writes time-sampled points and normals
through :class:`warpwater.io.StageWriter` and body transforms through
:class:`warpwater.io.usd_physics.BodyPrimWriter`.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field

import numpy as np

from .bodies.integrator import WATER_OUTPUTS as BODY_WATER_OUTPUTS
from .bodies.spec import BodySolverSettings, BodySpec
from .core import WarpwaterError, check_finite, check_int, check_positive, resolve_device
from .waves import FlatWater, LayeredWaves, SineWaves, WaveModel
from .waves.waveset import fbm_waves
from .scene_bodies import _body_groups, body_notes, water_index_for  # noqa: F401 (water_index_for: public)

SURFACE_ATTRIBUTES = ("size", "resolution", "center")
"""``warpwater:`` attributes of a water prim that shape its grid rather than its waves."""


@dataclass
class WaterBody:
    """One water prim: a wave model (None = static) on a grid or on an authored mesh."""

    model: WaveModel | None
    prim_path: str = "/World/Water"
    size: tuple[float, float] = (100.0, 100.0)
    """Grid extent (x, z) [m] (ignored for authored meshes)."""
    resolution: tuple[int, int] = (129, 129)
    """Grid vertices per side (ignored for authored meshes)."""
    center: tuple[float, float] = (0.0, 0.0)
    rest_points: np.ndarray | None = None
    """Authored mesh points (V, 3) in the prim's local frame, or None for a grid."""
    faces: np.ndarray | None = None
    normals: np.ndarray | None = None
    uvs: np.ndarray | None = None
    local_to_world: np.ndarray | None = None
    material: object | None = None
    """A :class:`warpwater.io.WaterMaterial`, or None for the default."""
    optics: object | None = None
    """A :class:`warpwater.io.water_optics.WaterOptics` (the authored ``warpwater:`` optics), or
    None: the renderer's default (pure water)."""
    inputs: object | None = None
    """A :class:`warpwater.io.usd_sources.WaterInputs` (impulses, follow target, moving sources of
    a dynamic layer; ``warpwater.scene_dynamic``), or None."""
    frames: object | None = None
    """A simulated stage's written frames of dynamic water (:class:`warpwater.io.usd_frames.WaterFrames`),
    which renderers play back (``scene_dynamic.attach_frames``), or None."""
    foam_sim: object | None = None
    """A :class:`warpwater.scene_foam.FoamSpec` (the foam field and spray, issue 21), or None."""

    def surface(self, device=None, outputs=None):
        """The :class:`~warpwater.surface.WaterSurface` of this body (``outputs``: what it computes
        per update, None = everything that applies)."""
        from .surface import WaterSurface

        return WaterSurface(self.model, size=self.size, resolution=self.resolution, center=self.center,
                            rest_points=self.rest_points, faces=self.faces, normals=self.normals, uvs=self.uvs,
                            local_to_world=self.local_to_world, device=device, outputs=outputs)

    def attributes(self) -> dict:
        """The ``warpwater:`` attributes that describe this body (model name excluded)."""
        attrs = {} if self.model is None else dict(self.model.to_attributes())
        if self.rest_points is None:
            attrs.update(size=tuple(map(float, self.size)), resolution=tuple(map(int, self.resolution)),
                         center=tuple(map(float, self.center)))
        if self.foam_sim is not None:
            attrs.update(self.foam_sim.to_attributes())
        return attrs

    @property
    def model_name(self) -> str:
        return "static" if self.model is None else self.model.model_name

    def footprint(self) -> tuple[float, float, float, float] | None:
        """World (x_min, x_max, z_min, z_max) [m] the surface covers (grid or authored mesh; the
        bounds of its rest points in world space, the prim's transform applied)."""
        world = self.world_rest_points()
        return (float(world[:, 0].min()), float(world[:, 0].max()), float(world[:, 2].min()), float(world[:, 2].max()))

    def world_rest_points(self) -> np.ndarray:
        """Rest points in world (V, 3) (row-vector transform, as USD gives it): the authored mesh's,
        or a grid's four corners (its extent on y = 0 of the prim's frame)."""
        if self.rest_points is None:
            hx, hz = 0.5 * self.size[0], 0.5 * self.size[1]
            cx, cz = self.center
            pts = np.array([[cx - hx, 0.0, cz - hz], [cx + hx, 0.0, cz - hz], [cx - hx, 0.0, cz + hz],
                            [cx + hx, 0.0, cz + hz]])
        else:
            pts = np.asarray(self.rest_points, dtype=np.float64)
        m = np.eye(4) if self.local_to_world is None else np.asarray(self.local_to_world, dtype=np.float64)
        return pts @ m[:3, :3] + m[3, :3]

    def body_water_model(self) -> WaveModel:
        """The wave model floating bodies feel here: the water's model on its rest level (the mean
        world height of the rest surface: a water prim raised by its transform raises the waves
        the surface shows, so the bodies' water rises with it), or for a static mesh still water
        (:class:`FlatWater`) at that level."""
        level = float(self.world_rest_points()[:, 1].mean())
        if self.model is None:
            return FlatWater(level=level)
        if level == 0.0:
            return self.model
        layers = list(self.model.layers) if isinstance(self.model, LayeredWaves) else [self.model]
        flat = [i for i, w in enumerate(layers) if isinstance(w, FlatWater)]
        if flat:  # one flat layer at most (layer names are distinct): raise it
            w = layers[flat[0]]
            layers[flat[0]] = FlatWater(level=w.level + level, current=w.current)
        else:
            layers.append(FlatWater(level=level))
        return layers[0] if len(layers) == 1 else LayeredWaves(layers)


@dataclass
class Scene:
    """Water bodies, floating rigid bodies, and the camera and sun written beside them."""

    water: list[WaterBody]
    camera: object | None = None
    """A :class:`warpwater.io.CameraSpec`."""
    sun: object | None = None
    """A :class:`warpwater.io.SunSpec`."""
    fps: float = 24.0
    meshes: list = field(default_factory=list)
    """Other scene geometry carried through (read from USD), for renderers."""
    bodies: list[BodySpec] = field(default_factory=list)
    """Floating rigid bodies (:class:`warpwater.bodies.BodySpec`), stepped on the water by :func:`simulate`."""
    body_solver: BodySolverSettings = field(default_factory=BodySolverSettings)
    """Substeps, water density, gravity and default drags of the bodies' solver."""
    dome: object | None = None
    """A :class:`warpwater.io.usd_read.DomeSpec` read from the stage (for renderers; written back by simulate)."""
    body_tracks: dict = field(default_factory=dict)
    """Body prim path -> (time_codes (T,), positions (T, 3), orientations (T, 4) xyzw): the
    time-sampled poses of an already simulated stage (read by :func:`load_scene`), which renderers
    follow; empty for a scene that is yet to be simulated."""
    source_path: str | None = None
    """The USD file the scene was read from (:func:`load_scene`), or None; :func:`simulate`
    refuses to write over it unless told to."""


def _yaw_roll(yaw_deg: float, roll_deg: float = 0.0) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a roll about Z followed by a yaw about Y [deg]."""
    y, r = np.radians(yaw_deg) / 2, np.radians(roll_deg) / 2
    qy = np.array([0.0, np.sin(y), 0.0, np.cos(y)])
    qr = np.array([0.0, 0.0, np.sin(r), np.cos(r)])
    v = qy[3] * qr[:3] + qr[3] * qy[:3] + np.cross(qy[:3], qr[:3])
    return (*map(float, v), float(qy[3] * qr[3] - qy[:3] @ qr[:3]))


def default_bodies(z0: float = -58.0) -> list[BodySpec]:
    """The demo's floating bodies, placed around world z = ``z0`` [m]: three
    crates of densities 300, 550 and 800 kg/m^3, a buoy (sphere, 250 kg/m^3) and a log
    (capsule, 600 kg/m^3). Each starts near its still-water equilibrium (box centre at
    h (1/2 - rho_b / rho_w))."""
    wood, dark, red = (0.55, 0.38, 0.2), (0.35, 0.24, 0.14), (0.8, 0.15, 0.1)
    return [
        BodySpec("box", density=300.0, half_extents=(0.5, 0.5, 0.5), position=(-3.0, 0.2, z0 + 2.0),
                 orientation=_yaw_roll(15.0), name="CrateLight", color=wood),
        BodySpec("box", density=550.0, half_extents=(0.6, 0.4, 0.45), position=(-0.6, -0.04, z0 + 4.0),
                 orientation=_yaw_roll(-30.0), name="Crate", color=wood),
        BodySpec("box", density=800.0, half_extents=(0.4, 0.4, 0.4), position=(1.6, -0.24, z0 + 1.0),
                 orientation=_yaw_roll(40.0), name="CrateHeavy", color=dark),
        BodySpec("sphere", density=250.0, radius=0.45, position=(3.4, 0.15, z0 + 5.0), name="Buoy", color=red),
        BodySpec("capsule", density=600.0, radius=0.22, half_height=1.1, position=(0.8, 0.0, z0 - 1.5),
                 orientation=_yaw_roll(70.0, 90.0), samples_per_axis=(3, 8, 3), name="Log", color=dark),
    ]


def default_scene(resolution: int = 65, size: float = 160.0, bodies: bool = True, ocean_resolution: int = 128) -> Scene:
    """The built-in sea: a two-cascade FFT ocean (JONSWAP, 10 m/s wind over 100 km of fetch,
    Hasselmann spreading, choppy, with foam; a persistent foam field and spray where it breaks,
    issue 21) plus light sharpened fBm detail, a camera on a low
    deck looking across the water, a low afternoon sun ahead (a glitter path) and, with
    ``bodies``, three crates, a buoy and a log floating 14 m in front of the camera. The water
    carries the default :class:`~warpwater.io.WaterMaterial`, so the written stage binds it and
    renders as the scene does."""
    from .io import CameraSpec, SunSpec, WaterMaterial
    from .waves import SpectralOcean, Spectrum

    ocean = SpectralOcean(Spectrum("jonswap", wind_speed=10.0, fetch=100_000.0, direction=20.0,
                                   spreading="hasselmann"),
                          resolution=ocean_resolution, patch_sizes=(250.0, 37.0), choppiness=0.9, seed=7,
                          foam_threshold=0.7)
    detail = SineWaves(fbm_waves(octaves=8, wavelength=2.5, amplitude=0.015, amplitude_gain=0.8,
                                 frequency_gain=1.25, direction=20.0, spread=120.0, seed=11),
                       sharpness=1.5, warp=0.2)
    from .scene_foam import FoamSpec

    foam = FoamSpec(foam={"resolution": 256, "crest_threshold": 0.75, "crest_rate": 3.0},  # persistent foam, and
                    spray={"budget": 50_000, "rate": 300.0, "threshold": 0.66, "seed": 7})  # spray where it breaks
    water = WaterBody(LayeredWaves([ocean, detail]), size=(size, size), resolution=(resolution, resolution),
                      material=WaterMaterial(), foam_sim=foam)  # a UsdPreviewSurface in the stage; demo.png renders with it
    camera = CameraSpec(position=(0.0, 6.0, -size * 0.45), target=(0.0, 0.0, size * 0.1), focal_length=28.0)
    sun = SunSpec(direction=(-0.25, -0.35, -0.9), intensity=3.0)  # low sun ahead: a glitter path
    floating = default_bodies(z0=-size * 0.45 + 14.0) if bodies else []
    if floating:  # start each body at its still-water offset from the local sea surface at t = 0
        from .bodies.water_query import query_water

        xz = np.array([[b.position[0], b.position[2]] for b in floating])
        heights = query_water(water.model, xz, 0.0).height.numpy()
        for b, h in zip(floating, heights):
            b.position = (b.position[0], b.position[1] + float(h), b.position[2])
    return Scene(water=[water], camera=camera, sun=sun, fps=24.0, bodies=floating)


# --------------------------------------------------------------------------------------------
# USD <-> Scene


FILE_ATTRIBUTES = ("flow_map",)
"""``warpwater:`` attributes holding file paths; relative ones are relative to the stage's folder."""


def _anchor_paths(attrs: dict, stage_dir: str | None) -> dict:
    for key in list(attrs):
        if key.rsplit(":", 1)[-1] in FILE_ATTRIBUTES and stage_dir is not None:
            value = os.fspath(attrs[key])
            if value and not os.path.isabs(value):
                attrs[key] = os.path.join(stage_dir, value)
    return attrs


def water_body_from_data(data, stage_dir: str | None = None) -> WaterBody:
    """A :class:`WaterBody` from a :class:`warpwater.io.WaterPrimData` read off a stage
    (``stage_dir``: the stage's folder, against which relative file attributes resolve)."""
    attrs = _anchor_paths(dict(data.attributes), stage_dir)
    surface = {k: attrs.pop(k) for k in SURFACE_ATTRIBUTES if k in attrs}
    where = f"water prim {data.path}"
    from .io.usd_sources import split_water_inputs

    attrs, inputs = split_water_inputs(data.model_name, attrs, where)  # a dynamic layer's impulses, follow...
    if data.model_name == "static":
        if data.points is None or data.face_indices is None:
            raise WarpwaterError(f"{where}: warpwater:model = 'static' needs a UsdGeom.Mesh with points and faces")
        if attrs:
            raise WarpwaterError(f"{where}: a static water mesh takes no wave attributes, got {sorted(attrs)}")
        return WaterBody(None, prim_path=data.path, rest_points=data.points, faces=data.face_indices,
                         normals=data.normals, uvs=data.uv, local_to_world=data.local_to_world,
                         material=data.material, optics=getattr(data, "optics", None))
    from .io.usd_read import model_from_attributes, with_obstacle_waterlines

    if getattr(data, "obstacle_meshes", None):
        attrs = with_obstacle_waterlines(attrs, data, where)
    from .scene_foam import pop_foam_attributes

    foam_sim = pop_foam_attributes(attrs, where)  # warpwater:foamfield_*, spray_* (issue 21)
    model = model_from_attributes(data.model_name, attrs, where)
    body = WaterBody(model, prim_path=data.path, local_to_world=data.local_to_world, material=data.material,
                     optics=getattr(data, "optics", None), inputs=inputs, foam_sim=foam_sim)
    if surface:
        size = check_positive(f"{where}: warpwater:size", surface.get("size", body.size))
        res = surface.get("resolution", body.resolution)
        body.size = (float(size[0]), float(size[1]))
        body.resolution = (check_int(f"{where}: warpwater:resolution[0]", res[0], 2, 1 << 14),
                           check_int(f"{where}: warpwater:resolution[1]", res[1], 2, 1 << 14))
        center = check_finite(f"{where}: warpwater:center", surface.get("center", body.center))
        body.center = (float(center[0]), float(center[1]))
    elif data.points is not None and data.face_indices is not None:
        # an authored mesh displaced by the model at its own vertices
        body.rest_points, body.faces, body.uvs = data.points, data.face_indices, data.uv
    return body


def load_scene(path: str | os.PathLike, water_prim: str | None = None, body_prims: list[str] | None = None) -> Scene:
    """Read a :class:`Scene` from a USD stage: every prim carrying ``warpwater:model`` (or only
    ``water_prim``), every enabled UsdPhysics rigid body (or only ``body_prims``) and the
    first ``PhysicsScene``'s solver settings (see ``warpwater.io.usd_physics``). Meshes that
    are bodies' collision shapes are not carried as scenery."""
    from .io import read_scene
    from .io.usd_physics import read_bodies, read_body_frames, read_body_solver
    from .io.usd_stage import open_stage

    stage = open_stage(path)  # parsed once, read by every reader below
    data = read_scene(path, water_prim=water_prim, stage=stage)
    stage_dir = os.path.dirname(os.path.abspath(os.fspath(path)))
    water = [water_body_from_data(w, stage_dir) for w in data.water]
    from .scene_dynamic import attach_dynamic

    attach_dynamic(stage, path, water)  # moving sources, follow targets, written dynamic frames
    bodies = read_bodies(stage, body_prims=body_prims)
    solver = read_body_solver(stage) or BodySolverSettings()
    body_paths = [b.prim_path for b in bodies if b.prim_path]
    meshes = [m for m in data.meshes
              if not any(m.path == p or m.path.startswith(p + "/") for p in body_paths)]
    tracks = {}
    for b in bodies:
        if b.prim_path:
            try:
                times, pos, ori = read_body_frames(stage, b.prim_path)
            except WarpwaterError:
                continue  # no time-sampled translate/orient: a body yet to be simulated
            if len(times) > 0:
                tracks[b.prim_path] = (times, pos, ori)
    return Scene(water=water, camera=data.camera, sun=data.sun, fps=data.fps, meshes=meshes, bodies=bodies,
                 body_solver=solver, dome=getattr(data, "dome", None), body_tracks=tracks,
                 source_path=os.path.abspath(os.fspath(path)))


# --------------------------------------------------------------------------------------------
# simulation

WRITE_OUTPUTS = ("points", "normals", "velocities", "foam")
"""What :func:`simulate` can write per frame for each water mesh (``write=``, CLI ``--write``):
time-sampled ``points`` (and ``extent``; always), ``normals``, ``velocities`` (UsdGeom.PointBased,
stage units per second, for motion blur) and ``primvars:foam`` (where the model has foam)."""
DEFAULT_WRITE = ("points", "normals", "foam")
"""``write=None``: points, normals and, where the model has foam, foam."""
BODY_WAVE_OUTPUTS = BODY_WATER_OUTPUTS
"""What floating bodies read from their water's wave model (``water_query`` inverts the
displacement with its derivatives; buoyancy uses the normal and the water velocity):
:data:`warpwater.bodies.integrator.WATER_OUTPUTS`."""


def check_write(write, name: str = "write") -> tuple[str, ...]:
    """``write`` (None, names of WRITE_OUTPUTS, or one comma-separated string) as a tuple in
    WRITE_OUTPUTS order with "points" in it; a clear error naming ``name`` otherwise."""
    if write is None:
        return DEFAULT_WRITE
    items = write.split(",") if isinstance(write, str) else write
    try:
        items = [w.strip() if isinstance(w, str) else w for w in items]
    except TypeError:
        raise WarpwaterError(f"{name} must be names from {', '.join(WRITE_OUTPUTS)}, got {write!r}") from None
    bad = [w for w in items if w not in WRITE_OUTPUTS]
    if bad or not items:
        raise WarpwaterError(f"{name} must be a non-empty list of {', '.join(WRITE_OUTPUTS)} (comma-separated on the "
                             f"command line), got {write!r}" + (f": unknown {bad}" if bad else ""))
    return tuple(w for w in WRITE_OUTPUTS if w in items or w == "points")


MAX_FRAMES = 100_000
"""Most frames one :func:`simulate` call writes."""
FPS_RANGE = (1e-3, 1e6)
"""Frame rates [1/s] :func:`simulate` accepts (1000 s to 1 us per frame)."""


def _check_fps(scene: Scene, fps) -> float:
    name = "fps" if fps is not None else "fps (the scene's timeCodesPerSecond)"
    value = scene.fps if fps is None else fps
    lo, hi = FPS_RANGE
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if not lo <= v <= hi:  # False for NaN
        raise WarpwaterError(f"{name} must be a frame rate in [{lo:g}, {hi:g}] frames per second, got {value!r}")
    return v


def _check_start_time(start_time, frames: int, fps: float) -> float:
    """A finite start time [s] at which float64 still resolves each frame's time to 1/1000 of a frame."""
    start = float(check_finite("start_time", start_time))
    t_end = abs(start) + (frames - 1) / fps
    if np.spacing(t_end) > 1e-3 / fps:
        limit = 1e-3 / fps / np.finfo(np.float64).eps
        raise WarpwaterError(f"start_time must be within +-{limit:.3g} s at fps = {fps:g} (float64 resolves a time "
                             f"near {t_end:.3g} s only to {np.spacing(t_end):.3g} s, over 1/1000 of a frame), "
                             f"got {start_time!r}")
    return start


def _check_not_source(scene: Scene, out_path, overwrite: bool) -> None:
    """Refuse to write over the stage the scene was read from (unless ``overwrite``)."""
    src, out = scene.source_path, os.fspath(out_path)
    if overwrite or src is None or not os.path.exists(out) or not os.path.exists(src):
        return
    if os.path.samefile(src, out):
        raise WarpwaterError(f"out_path (--out) {out!r} is the scene's own file {src!r}: simulating would overwrite the "
                             "authoring stage; write to another file, or pass overwrite=True (CLI: --force)")


def _vertex_count(body: WaterBody) -> int:
    if body.rest_points is not None:
        return int(np.asarray(body.rest_points).reshape(-1, 3).shape[0])
    return int(body.resolution[0]) * int(body.resolution[1])


def _surface_outputs(body: WaterBody, write: tuple[str, ...]) -> tuple[str, ...]:
    """The outputs of ``write`` that apply to ``body`` (foam only where its model has foam)."""
    has_foam = body.model is not None and body.model.has_foam
    return tuple(w for w in write if w != "foam" or has_foam)


def _check_stage_memory(scene: Scene, frames: int, write: tuple[str, ...] = DEFAULT_WRITE) -> int:
    """Estimate the in-memory stage (every frame is held until it is saved) and refuse early."""
    from .core import check_memory
    from .io.usd_write import frame_bytes

    def one(w):
        out = _surface_outputs(w, write)
        vec3 = sum(o in out for o in ("points", "normals", "velocities"))
        foam = "foam" in out or (w.foam_sim is not None and "foam" in write)  # a foam field's primvar (issue 21)
        return frame_bytes(_vertex_count(w), int(foam), vec3)

    from .scene_foam import spray_frame_bytes

    per_frame = sum(one(w) for w in scene.water) + spray_frame_bytes(scene)
    verts = sum(_vertex_count(w) for w in scene.water)
    return check_memory("frames", frames * per_frame, "cpu",
                        f"{frames} frames of {verts} water vertices, held in the USD stage until it is saved "
                        f"({per_frame / 1e6:.3g} MB per frame)")


def simulate(scene: Scene, out_path: str | os.PathLike, frames: int = 48, fps: float | None = None,
             start_time: float = 0.0, device=None, progress: bool = True, overwrite: bool = False,
             write=None) -> str:
    """Advance every water body and floating body for ``frames`` frames at ``fps`` and write an
    animated stage.

    Frame f is at time t = start_time + f / fps [s] and time code f. The stage gets the water
    meshes (time-sampled points and normals; the rest surface, the prim's transform and its
    material as the scene has them, so the output loads as the same scene and simulates and
    renders again with the same result), the scene's camera and sun, and each body's
    ``warpwater:`` attributes. Floating bodies are stepped on the
    device between frames by one ``BodySolver.step(model, water_model, ..., dt=1/fps, t)`` (the
    solver substeps to stay stable, at least ``scene.body_solver.substeps`` times) on the same
    wave model object as the surface they float on (:func:`water_index_for`; a static mesh
    counts as still water at its mean height; a body over no water falls under gravity alone);
    their shape-frame poses are written every frame
    as time-sampled ``xformOp:translate``/``xformOp:orient`` on UsdPhysics rigid-body prims.
    Bodies that fall (over no water) or sink (denser than the water) get a one-line
    ``warnings.warn`` note naming them. Over water with a dynamic layer the bodies are instead
    two-way coupled to it (``CoupledStep``, once per layer step, with the stage's moving sources,
    impulses and follow target: :mod:`warpwater.scene_dynamic`; 1/fps must be whole layer steps).

    ``frames`` in [1, MAX_FRAMES] and bounded by memory (the stage is held until it is saved:
    about ``usd_write.frame_bytes`` per frame); ``fps`` in FPS_RANGE. ``out_path`` may not be
    the file the scene was read from unless ``overwrite``.

    ``write``: what each water mesh gets per frame, names of :data:`WRITE_OUTPUTS` ("points"
    always; None = points, normals and foam where the model has foam). Only that is computed:
    each surface evaluates just those outputs (an FFT ocean that only writes points runs only
    its displacement transforms) and builds no BVH; floating bodies require what they read of
    their water's model (:data:`BODY_WAVE_OUTPUTS`).
    Written atomically; a non-finite body pose raises and leaves no file.
    """
    import warnings

    from .io import StageWriter
    from .io.usd_physics import BodyPrimWriter

    frames = check_int("frames", frames, 1, MAX_FRAMES)
    write = check_write(write)
    fps = _check_fps(scene, fps)
    start_time = _check_start_time(start_time, frames, fps)
    if not scene.water:
        raise WarpwaterError("scene has no water body to simulate")
    _check_not_source(scene, out_path, overwrite)
    _check_stage_memory(scene, frames, write)
    from .scene_dynamic import SceneDriver

    dynamic = SceneDriver(scene, fps)  # refuses a dynamic layer's dt that does not divide 1/fps
    device = resolve_device(device)
    writer = StageWriter(out_path, fps=fps, start_time_code=0.0)
    surfaces = add_water_prims(scene, writer, write, device)
    add_scenery(scene, writer, fps)
    groups = _body_groups(scene, fps, device)
    dynamic.start(groups, start_time, device, writer.stage)
    from .scene_foam import FoamDriver

    foam = FoamDriver(scene, fps, device, writer.stage, write, groups)  # foam fields and spray (issue 21)
    for note in body_notes(scene, groups):
        warnings.warn(note, stacklevel=2)
    body_writer = BodyPrimWriter(writer.stage, scene.bodies, scene.body_solver) if scene.bodies else None
    bar = _progress(frames, progress, desc=f"simulate {os.path.basename(os.fspath(out_path))}")
    frame_loop(scene, writer, surfaces, range(frames), frames, fps, start_time, dynamic, groups, body_writer, bar,
               foam)
    bar.close()
    dynamic.finish()
    writer.set_time_range(0.0, float(frames - 1))
    return writer.save()


def add_water_prims(scene: Scene, writer, write: tuple[str, ...], device, indices=None, built=None) -> dict:
    """Build the surface of each water body (all, or those of ``indices``; ``built``: surfaces
    {index: surface} built before, reused) and add its prim to ``writer`` (topology, UVs, rest
    points and normals, attributes, material, optics, transform); returns {water index: surface}
    in scene order."""
    surfaces = {}
    for i, body in enumerate(scene.water):
        if indices is not None and i not in indices:
            continue
        surf = built[i] if built is not None and i in built else body.surface(device, outputs=_surface_outputs(body, write))
        surfaces[i] = surf
        m = body.local_to_world
        writer.add_water(body.prim_path, surf.faces_numpy(), surf.uvs.numpy(), body.attributes(), body.model_name,
                         material=body.material, rest_points=surf.rest.numpy(),
                         rest_normals=None if surf.normals is None else surf.normals.numpy(),
                         optics=body.optics, local_to_world=None if m is None or np.array_equal(m, np.eye(4)) else m)
    return surfaces


def add_scenery(scene: Scene, writer, fps: float) -> None:
    """Add the scene's meshes, camera, sun and dome to ``writer``."""
    for mesh in scene.meshes:
        writer.add_mesh(**_mesh_kwargs(mesh, fps / float(scene.fps)))
    if scene.camera is not None:
        writer.add_camera(scene.camera)
    if scene.sun is not None:
        writer.add_sun(scene.sun)
    if scene.dome is not None:
        writer.add_dome(scene.dome, prim_path=scene.dome.path if scene.dome.path.startswith("/World/")
                        else "/World/DomeLight")


def frame_loop(scene: Scene, writer, surfaces: dict, frame_range, frames: int, fps: float, start_time: float,
               dynamic=None, groups=(), body_writer=None, bar=None, foam=None) -> None:
    """The frames ``frame_range`` of :func:`simulate`: frame f at t = start_time + f / fps, time
    code f. Per frame: the dynamic layers' drivers (``dynamic``, a started SceneDriver, or None),
    each surface of ``surfaces`` updated to t and written, then (with ``body_writer``) the bodies'
    poses written and the body groups stepped by 1/fps unless f is the last of ``frames``; ``foam``: a
    :class:`warpwater.scene_foam.FoamDriver` (foam fields and spray, issue 21), or None."""
    from .scene_dry import DryFaces

    com_offset = np.zeros((len(scene.bodies), 3))
    for g in groups:
        com_offset[g.indices] = g.model.body_com_offset
    poses = np.zeros((len(scene.bodies), 7))
    dry = DryFaces(groups, next(iter(surfaces.values())).points.device if surfaces else None)  # hull masking
    for f in frame_range:
        t = start_time + f / fps
        if dynamic is not None:
            dynamic.frame(f, t)  # dynamic layers' sources, impulses, coupled bodies; the boat's hull
        for i, surf in surfaces.items():
            body = scene.water[i]
            surf.update(t)
            extra = None if surf.foam is None else {"foam": surf.foam.numpy()}
            if foam is not None:
                extra = foam.frame(body, surf, f, t, extra)
            writer.write_water_frame(body.prim_path, float(f), surf.points.numpy(),
                                     None if surf.normals is None else surf.normals.numpy(), extra,
                                     velocities=None if surf.velocities is None else surf.velocities.numpy())
            dry.write(writer.stage, body.prim_path, float(f), surf)
        if body_writer is not None:
            for g in groups:
                poses[g.indices] = g.s0.body_q.numpy()
            body_writer.write_frame(float(f), com_offset, poses)
            if f + 1 < frames:
                for g in groups:
                    g.step(1.0 / fps, t)
        if bar is not None:
            bar.update(1)


def _mesh_kwargs(mesh, time_scale: float = 1.0) -> dict:
    """StageWriter.add_mesh arguments for a :class:`warpwater.io.MeshData` (scenery carried
    through with its colours, textures and animation; ``time_scale``: output / input time codes
    per second, so an animated mesh keeps its timing in seconds)."""
    times = getattr(mesh, "point_time_codes", None)
    return dict(prim_path=mesh.path, points=mesh.points, face_indices=mesh.face_indices, normals=mesh.normals,
                uv=mesh.uv, color=mesh.color, local_to_world=mesh.local_to_world,
                emissive_color=getattr(mesh, "emissive_color", None),
                diffuse_texture=getattr(mesh, "diffuse_texture", None),
                emissive_texture=getattr(mesh, "emissive_texture", None),
                face_uv=getattr(mesh, "face_uv", None),
                point_time_codes=None if times is None else np.asarray(times, np.float64) * time_scale,
                point_samples=getattr(mesh, "point_samples", None))


def _progress(total: int, enabled: bool, desc: str):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="frame", disable=not enabled, leave=False)


def with_overrides(scene: Scene, resolution: int | None = None) -> Scene:
    """A copy of ``scene`` with every grid's resolution replaced (authored meshes unchanged)."""
    if resolution is None:
        return scene
    res = check_int("resolution", resolution, 2, 1 << 14)
    water = [dataclasses.replace(w, resolution=(res, res)) if w.rest_points is None else w for w in scene.water]
    return dataclasses.replace(scene, water=water)

"""Scenes: what is simulated (water bodies, camera, sun), the built-in default scene, and the
simulation loop that writes an animated USD stage.

A :class:`Scene` is plain data. :func:`load_scene` reads one from a USD stage (see
docs/usd-schema.md); :func:`simulate` advances every water surface frame by frame on the device
and writes time-sampled points and normals through :class:`warpwater.io.StageWriter`.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field

import numpy as np

from .core import WarpwaterError, check_finite, check_int, check_positive, resolve_device
from .waves import GerstnerWaves, LayeredWaves, SineWaves, WaveModel, model_class
from .waves.waveset import fbm_waves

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

    def surface(self, device=None):
        from .surface import WaterSurface

        return WaterSurface(self.model, size=self.size, resolution=self.resolution, center=self.center,
                            rest_points=self.rest_points, faces=self.faces, normals=self.normals, uvs=self.uvs,
                            local_to_world=self.local_to_world, device=device)

    def attributes(self) -> dict:
        """The ``warpwater:`` attributes that describe this body (model name excluded)."""
        attrs = {} if self.model is None else dict(self.model.to_attributes())
        if self.rest_points is None:
            attrs.update(size=tuple(map(float, self.size)), resolution=tuple(map(int, self.resolution)),
                         center=tuple(map(float, self.center)))
        return attrs

    @property
    def model_name(self) -> str:
        return "static" if self.model is None else self.model.model_name


@dataclass
class Scene:
    """Water bodies plus the camera and sun written beside them."""

    water: list[WaterBody]
    camera: object | None = None
    """A :class:`warpwater.io.CameraSpec`."""
    sun: object | None = None
    """A :class:`warpwater.io.SunSpec`."""
    fps: float = 24.0
    meshes: list = field(default_factory=list)
    """Other scene geometry carried through (read from USD), for renderers."""


def default_scene(resolution: int = 65, size: float = 160.0) -> Scene:
    """The built-in lake: Gerstner swell from an 8 m/s wind plus sharpened, domain-warped fBm
    detail, a camera on the shore looking across the water, and a low afternoon sun."""
    from .io import CameraSpec, SunSpec

    swell = GerstnerWaves.from_wind(wind_speed=8.0, direction=20.0, spread=35.0, count=10, seed=7, steepness=0.55)
    detail = SineWaves(fbm_waves(octaves=12, wavelength=6.0, amplitude=0.06, amplitude_gain=0.8,
                                 frequency_gain=1.25, direction=20.0, spread=120.0, seed=11),
                       sharpness=1.5, warp=0.4)
    water = WaterBody(LayeredWaves([swell, detail]), size=(size, size), resolution=(resolution, resolution))
    camera = CameraSpec(position=(0.0, 6.0, -size * 0.45), target=(0.0, 0.0, size * 0.1), focal_length=28.0)
    sun = SunSpec(direction=(-0.25, -0.35, -0.9), intensity=3.0)  # low sun ahead: a glitter path
    return Scene(water=[water], camera=camera, sun=sun, fps=24.0)


# --------------------------------------------------------------------------------------------
# USD <-> Scene


def water_body_from_data(data) -> WaterBody:
    """A :class:`WaterBody` from a :class:`warpwater.io.WaterPrimData` read off a stage."""
    attrs = dict(data.attributes)
    surface = {k: attrs.pop(k) for k in SURFACE_ATTRIBUTES if k in attrs}
    where = f"water prim {data.path}"
    if data.model_name == "static":
        if data.points is None or data.face_indices is None:
            raise WarpwaterError(f"{where}: warpwater:model = 'static' needs a UsdGeom.Mesh with points and faces")
        if attrs:
            raise WarpwaterError(f"{where}: a static water mesh takes no wave attributes, got {sorted(attrs)}")
        return WaterBody(None, prim_path=data.path, rest_points=data.points, faces=data.face_indices,
                         normals=data.normals, uvs=data.uv, local_to_world=data.local_to_world,
                         material=data.material)
    try:
        model = model_class(data.model_name).from_attributes(attrs)
    except WarpwaterError as exc:
        raise WarpwaterError(f"{where}: {exc}") from None
    body = WaterBody(model, prim_path=data.path, local_to_world=data.local_to_world, material=data.material)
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


def load_scene(path: str | os.PathLike, water_prim: str | None = None) -> Scene:
    """Read a :class:`Scene` from a USD stage (every prim carrying ``warpwater:model``)."""
    from .io import read_scene

    data = read_scene(path, water_prim=water_prim)
    water = [water_body_from_data(w) for w in data.water]
    return Scene(water=water, camera=data.camera, sun=data.sun, fps=data.fps, meshes=list(data.meshes))


# --------------------------------------------------------------------------------------------
# simulation


def simulate(scene: Scene, out_path: str | os.PathLike, frames: int = 48, fps: float | None = None,
             start_time: float = 0.0, device=None, progress: bool = True) -> str:
    """Advance every water body for ``frames`` frames at ``fps`` and write an animated stage.

    Frame f is at time t = start_time + f / fps [s] and time code f. The stage gets the water
    meshes (time-sampled points and normals), the scene's camera and sun, and each body's
    ``warpwater:`` attributes, so it can be simulated again. Written atomically.
    """
    from .io import StageWriter

    frames = check_int("frames", frames, 1, 100000)
    fps = float(check_positive("fps", scene.fps if fps is None else fps))
    start_time = float(check_finite("start_time", start_time))
    if not scene.water:
        raise WarpwaterError("scene has no water body to simulate")
    device = resolve_device(device)
    writer = StageWriter(out_path, fps=fps, start_time_code=0.0)
    surfaces = []
    for body in scene.water:
        surf = body.surface(device)
        surfaces.append(surf)
        writer.add_water(body.prim_path, surf.faces_numpy(), surf.uvs.numpy(), body.attributes(), body.model_name,
                         **({} if body.material is None else {"material": body.material}))
    for mesh in scene.meshes:
        writer.add_mesh(**_mesh_kwargs(mesh))
    if scene.camera is not None:
        writer.add_camera(scene.camera)
    if scene.sun is not None:
        writer.add_sun(scene.sun)
    bar = _progress(frames, progress, desc=f"simulate {os.path.basename(os.fspath(out_path))}")
    for f in range(frames):
        t = start_time + f / fps
        for body, surf in zip(scene.water, surfaces):
            surf.update(t)
            writer.write_water_frame(body.prim_path, float(f), surf.points.numpy(), surf.normals.numpy())
        bar.update(1)
    bar.close()
    writer.set_time_range(0.0, float(frames - 1))
    return writer.save()


def _mesh_kwargs(mesh) -> dict:
    """StageWriter.add_mesh arguments for a :class:`warpwater.io.MeshData` (scenery carried through)."""
    return dict(prim_path=mesh.path, points=mesh.points, face_indices=mesh.face_indices, normals=mesh.normals,
                uv=mesh.uv, color=mesh.color, local_to_world=mesh.local_to_world)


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

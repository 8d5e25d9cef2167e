"""From a :class:`warpwater.scene.Scene` (or a USD file) to ray-traced frames.

:class:`SceneRenderer` builds a :class:`~warpwater.render.scene_data.RenderScene` once and renders
frames at any time t: per frame it only displaces the water (``WaterSurface.update(t)``, the
same wave ``@wp.func`` as meshing and buoyancy), copies it to world space, refits its BVH and
moves time-sampled scenery; the environment cubemap, the static scenery BVHs and the material
arrays are built once. :func:`render_scene` and :func:`render_png` are one-call wrappers.

Mapping (USD / Scene -> renderer):

* **water bodies** (``Scene.water``): each :class:`~warpwater.scene.WaterBody` becomes a
  ``WaterSurface`` at time t. With one body that has a wave model, the shading normal at every
  water hit is the model's exact normal at the hit's rest point (per pixel); static water
  (``warpwater:model = "static"``) uses its authored (or, if none, area-weighted) vertex
  normals and must be a 2-manifold mesh. Several bodies are merged into one water mesh shaded
  with vertex normals. The first body's optics (``warpwater:optics`` / ``ior`` / ``absorption``
  / ``scattering`` / ``phase_g``) and UsdPreviewSurface (``WaterMaterial``: ``ior`` below
  ``warpwater:ior``, ``roughness``; ``diffuseColor`` rho as the deep water's body reflectance
  when no scattering coefficient is set) give the extinction and in-scatter, see
  :mod:`warpwater.render.water_optics`; absorption defaults to pure water's; opacity and
  metallic are not used.
* **scenery** (``Scene.meshes``): :class:`warpwater.io.MeshData` (USD meshes, or files through
  :func:`warpwater.io.meshes.mesh_data_from_file`) baked to world space with their
  ``local_to_world``; diffuse = ``color`` or the ``diffuse_texture``; emission =
  ``emissive_color`` or the ``emissive_texture`` (UsdUVTexture through the mesh's texture
  coordinates); meshes with time-sampled points follow them (linear interpolation at time
  code t * fps, held outside the samples). Ready :class:`~warpwater.render.scene_data.SceneMesh`
  objects are also accepted.
* **camera** (``CameraSpec``): position, target, up, focal length and horizontal aperture;
  the vertical field of view follows the image aspect (square pixels). No camera: a default
  one looks at the water from above its edge, and :attr:`SceneRenderer.notes` says so.
* **sun** (``SunSpec``, a UsdLux DistantLight): ``Sun(direction = -light direction,
  irradiance = intensity * color, angular_radius = radians(angle) / 2)`` (``inputs:angle`` is
  the disc's angular *diameter* [deg]).
* **environment**: a UsdLux DomeLight (``SceneData.dome`` / ``Scene.dome`` / the ``dome``
  argument) with a lat-long texture (OpenEXR orientation) baked to a cubemap, radiance =
  texel * color * intensity * 2^exposure; without a texture a uniform dome of that colour;
  without a dome the procedural daylight sky of the sun.
"""

import math
import os
import warnings

import numpy as np
import warp as wp

from ..io.water_optics import WaterOptics, differing_optics
from ..core import KERNEL_OPTIONS, RAY_BVH, WarpwaterError, check_finite, check_int, check_positive, resolve_device
from . import bands
from .camera import make_camera
from .dry_mask import DryVolume, dry_reach, dry_spec
from .environment import EnvironmentMap, Sun
from .frame_memory import check_frame_memory
from .image import save_image
from .raytrace import Renderer
from .scene_data import RenderScene, RenderWater
from .scene_scenery import Scenery, _normal_mat, _warp_mat, body_mesh_at_rest, body_mesh_track
from .texture import load_image
from .water_optics import water_render_optics

wp.set_module_options(KERNEL_OPTIONS)

DEFAULT_SUN = dict(elevation_deg=35.0, azimuth_deg=-60.0, irradiance=3.0)
"""The sun used when a scene has neither a DistantLight nor a dome."""


# --------------------------------------------------------------------------------------------
# kernels


@wp.kernel
def place_points(src_points: wp.array(dtype=wp.vec3), src_normals: wp.array(dtype=wp.vec3), m: wp.mat44,
                 normal_matrix: wp.mat44, offset: int, points: wp.array(dtype=wp.vec3),
                 normals: wp.array(dtype=wp.vec3), band_start: int):
    """points[offset + i] = M p_i; normals[offset + i] = normalize(M^-T n_i) (world space)."""
    i = wp.tid() + band_start
    points[offset + i] = wp.transform_point(m, src_points[i])
    n = wp.transform_vector(normal_matrix, src_normals[i])
    length = wp.length(n)
    if length > 1.0e-20:
        normals[offset + i] = n / length
    else:
        normals[offset + i] = wp.vec3(0.0, 1.0, 0.0)


@wp.kernel
def box_downsample(src: wp.array2d(dtype=wp.vec3), k: int, dst: wp.array2d(dtype=wp.vec3), band_start: int):
    """dst[i, j] = mean of the k x k block src[k i : k i + k, k j : k j + k] (supersampling)."""
    i, j = wp.tid()
    i += band_start
    acc = wp.vec3(0.0)
    for a in range(k):
        for b in range(k):
            acc = acc + src[k * i + a, k * j + b]
    dst[i, j] = acc / float(k * k)


# --------------------------------------------------------------------------------------------
# pieces


HORIZON_RADIUS = 2.0e4
"""Outer radius of the horizon skirt [m] (20 km: from 30 m up, its edge is < 0.1 deg below the horizon)."""


def horizon_skirt(nx: int, nz: int, rest: np.ndarray, center, rings=(4.0, 40.0), radius=HORIZON_RADIUS):
    """Rings of flat triangles from a grid's boundary out to ``radius`` [m] (host-side topology,
    built once).

    Args:
        nx, nz: grid vertices per side (vertex (i, j) has index j nx + i, as WaterSurface).
        rest: the grid's (nx nz, 3) rest points.
        center: (x, z) of the grid centre [m]; the skirt vertices lie on rays from it.
        rings: intermediate ring radii as multiples of the grid's largest boundary distance.
        radius: the outer ring's radius [m].

    Returns:
        (points (K, 3) float64 on y = 0 of the grid frame, faces (T, 3) int64 indexing
        [grid vertices..., skirt vertices...]), triangles wound like the grid (normal +Y).
    """
    i = np.arange(nx)
    j = np.arange(nz)
    loop = np.concatenate([i, (nx - 1) + nx * j[1:], (nz - 1) * nx + i[::-1][1:], nx * j[::-1][1:-1]])
    rest = np.asarray(rest, np.float64)
    c = np.array([center[0], 0.0, center[1]], np.float64)
    b = rest[loop]
    dirs = b - c
    dirs[:, 1] = 0.0
    half = float(np.max(np.linalg.norm(dirs, axis=1)))
    dirs /= np.maximum(np.linalg.norm(dirs, axis=1, keepdims=True), 1e-12)
    radii = [r * half for r in rings if r * half < radius] + [max(radius, 2.0 * half)]
    n_v, m = rest.shape[0], loop.size
    points = np.concatenate([c + dirs * r for r in radii])
    points[:, 1] = 0.0
    rows = [loop] + [n_v + k * m + np.arange(m) for k in range(len(radii))]
    faces = []
    for inner, outer in zip(rows[:-1], rows[1:]):
        a, bb = inner, np.roll(inner, -1)
        c0, d = outer, np.roll(outer, -1)
        faces += [np.stack([a, c0, bb], 1), np.stack([bb, c0, d], 1)]
    faces = np.concatenate(faces)
    allp = np.concatenate([rest, points])
    p = allp[faces]
    ny = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])[:, 1]
    faces[ny < 0] = faces[ny < 0][:, [0, 2, 1]]
    return points, faces


class _Water:
    """The water bodies of a scene as one world-space wp.Mesh, updated per frame.

    With ``extend`` (one grid body only) a flat skirt joins the grid's boundary to a ring
    :data:`HORIZON_RADIUS` away, so open water reaches the horizon; with a wave model the skirt
    is shaded by the model's per-pixel normals like the rest (its geometry stays flat).
    """

    def __init__(self, bodies, device, extend: bool = False):
        from ..io.meshes import check_mesh

        self.device = device
        self.bodies = list(bodies)
        self.surfaces = []
        offsets, faces, n = [], [], 0
        for body in self.bodies:
            where = f"water prim {body.prim_path}"
            if body.model is None:
                check_mesh(body.rest_points, body.faces, where, manifold=True)
            foam = body.model is not None and body.model.has_foam
            surf = body.surface(device, outputs=("points", "normals") + (("foam",) if foam else ()))  # no velocities
            surf.update(0.0)  # a static mesh without authored normals has them from its winding
            self.surfaces.append(surf)
            offsets.append(n)
            faces.append(surf.faces_numpy() + n)
            n += surf.vertex_count
        self.offsets = offsets
        from .water_playback import WaterPlayback  # a simulated stage's dynamic water, played back

        self.playback = [WaterPlayback(b.frames, device) if getattr(b, "frames", None) is not None
                         and b.frames.points.shape[1] == s.vertex_count else None for b, s in zip(self.bodies, self.surfaces)]
        from ..scene_dynamic import dynamic_layer

        for b, play in zip(self.bodies, self.playback):  # a foam field's frames: only the foam (issue 21)
            if play is not None:
                play.foam_only = dynamic_layer(b.model)[0] is None
        self.extended = bool(extend) and len(self.bodies) == 1 and self.surfaces[0].resolution is not None
        self.matrices = []
        for body in self.bodies:
            m = np.eye(4) if body.local_to_world is None else np.asarray(body.local_to_world, np.float64)
            self.matrices.append((m, _warp_mat(m), _normal_mat(m)))
        grid_count = n
        if self.extended:
            surf, body = self.surfaces[0], self.bodies[0]
            skirt_pts, skirt_faces = horizon_skirt(*surf.resolution, surf.rest.numpy(), body.center)
            faces = [surf.faces_numpy(), skirt_faces]
            n += skirt_pts.shape[0]
            rest = np.concatenate([surf.rest.numpy().astype(np.float64), skirt_pts])
            self.rest = wp.array(rest.astype(np.float32), dtype=wp.vec3, device=device)
            m = self.matrices[0][0]
            world = skirt_pts @ m[:3, :3] + m[3, :3]
            up = np.array([0.0, 1.0, 0.0]) @ np.linalg.inv(m[:3, :3]).T
            up /= np.linalg.norm(up)
        else:
            self.rest = self.surfaces[0].rest if len(self.surfaces) == 1 else None
        self.points = wp.zeros(n, dtype=wp.vec3, device=device)
        self.normals = wp.zeros(n, dtype=wp.vec3, device=device)
        # per-vertex foam of the bodies that have it (the spectral ocean); the horizon skirt has none
        self.foam = wp.zeros(n, dtype=float, device=device) if any(
            s.foam is not None or (p is not None and p.foam is not None) for s, p in zip(self.surfaces, self.playback)) else None
        if self.extended:
            tail = slice(grid_count, n)
            self.points[tail].assign(wp.array(world.astype(np.float32), dtype=wp.vec3, device=device))
            self.normals[tail].fill_(wp.vec3(*up.astype(np.float32)))
        if len(faces) == 1:
            indices = self.surfaces[0].indices
        else:
            indices = wp.array(np.concatenate(faces).astype(np.int32).ravel(), dtype=wp.int32, device=device)
        self._place()
        self.mesh = wp.Mesh(points=self.points, indices=indices, bvh_constructor=RAY_BVH)
        self.animated = any(b.model is not None for b in self.bodies)
        self.per_pixel = len(self.bodies) == 1 and self.bodies[0].model is not None and (
            self.playback[0] is None or self.playback[0].foam_only)

    def _place(self):
        for surf, off, (_, m, nm), play in zip(self.surfaces, self.offsets, self.matrices, self.playback):
            bands.launch(place_points, surf.vertex_count, [surf.points, surf.normals, m, nm, off],
                         [self.points, self.normals], self.device)
            foam = surf.foam if surf.foam is not None or play is None else play.current_foam  # a foam field's
            if foam is not None:
                wp.copy(self.foam, foam, dest_offset=off, src_offset=0, count=surf.vertex_count)

    def update(self, t: float):
        if not self.animated:
            return
        for body, surf, play in zip(self.bodies, self.surfaces, self.playback):
            if play is not None and not play.foam_only:
                play.apply(t, surf)
            elif body.model is not None:
                surf.update(t)
                if play is not None:
                    play.apply(t, surf)  # the foam
        self._place()
        self.mesh.refit()

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """World-space (min, max) of the water's rest geometry (host; used once for a default camera)."""
        lo, hi = [], []
        for surf, (m, _, _) in zip(self.surfaces, self.matrices):
            r = surf.rest.numpy().astype(np.float64)
            w = r @ m[:3, :3] + m[3, :3]
            lo.append(w.min(0))
            hi.append(w.max(0))
        return np.min(lo, axis=0), np.max(hi, axis=0)


def sun_from_spec(spec) -> Sun:
    """Renderer sun of a :class:`warpwater.io.SunSpec` (DistantLight)."""
    d = check_finite("sun.direction", spec.direction)
    if d.shape != (3,) or np.linalg.norm(d) < 1e-12:
        raise WarpwaterError(f"sun.direction must be a non-zero 3-vector, got {spec.direction!r}")
    intensity = float(check_positive("sun.intensity", spec.intensity, allow_zero=True))
    color = check_positive("sun.color", spec.color, allow_zero=True)
    angle = float(check_positive("sun.angle", spec.angle, allow_zero=True))
    radius = min(max(math.radians(angle) / 2.0, 1.0e-4), 0.5 * math.pi - 1e-6)
    return Sun(direction=tuple(-d), irradiance=tuple(intensity * color), angular_radius=radius)


def camera_from_spec(spec, width: int, height: int):
    """Renderer camera of a :class:`warpwater.io.CameraSpec` (horizontal aperture, square pixels)."""
    return make_camera(spec.position, spec.target, spec.up, focal_length=spec.focal_length,
                       horizontal_aperture=spec.horizontal_aperture, vertical_aperture=None,
                       width=width, height=height)


def environment_from_dome(dome, sun: Sun | None, device) -> EnvironmentMap:
    """EnvironmentMap of a :class:`warpwater.io.usd_read.DomeSpec` (see the module docstring)."""
    scale = float(dome.intensity) * 2.0 ** float(dome.exposure)
    scale = float(check_positive(f"dome light {dome.path} intensity * 2^exposure", scale, allow_zero=True))
    color = check_positive(f"dome light {dome.path} color", dome.color, allow_zero=True)
    if dome.texture_file is None:
        return EnvironmentMap.constant(tuple(color * scale), sun=sun, device=device)
    if dome.texture_format not in ("automatic", "latlong"):
        raise WarpwaterError(f"dome light {dome.path}: inputs:texture:format {dome.texture_format!r} is not "
                             "supported; use a lat-long texture ('latlong' or 'automatic')")
    img = load_image(dome.texture_file, "auto", name=f"dome light {dome.path} texture file")
    m = np.asarray(dome.local_to_world, np.float64)
    return EnvironmentMap.from_dome(img, rotation=m[:3, :3].T, color=tuple(color), intensity=scale, sun=sun,
                                    device=device)


def _default_camera_spec(lo: np.ndarray, hi: np.ndarray):
    from ..io import CameraSpec

    c = 0.5 * (lo + hi)
    r = max(float(np.max(hi - lo)) * 0.5, 1.0)
    target = (float(c[0]), float(c[1]), float(c[2]))
    position = (float(c[0]), float(hi[1] + 0.45 * r), float(c[2] - 1.25 * r))
    return CameraSpec(position=position, target=target, focal_length=24.0)


# --------------------------------------------------------------------------------------------
# the renderer


DEFAULT_SUPERSAMPLE = 2
"""k x k rays per pixel of the image writers by default: an FFT ocean sparkles at 1 (ocean_spectral.usda, 320 x 180, vs
an 8 x 8 reference: RMS error 0.096, 19.8% of pixels off by > 0.1 at 1 ray; 0.049 and 7.9% at
2 x 2, for 3.4x the time; docs/rendering.md "Supersampling"). ``warpwater render --supersample``
has the same default."""


class SceneRenderer:
    """Renders a :class:`warpwater.scene.Scene` at any time t (caches everything time-independent).

    Args:
        scene: the scene (water bodies, camera, sun, scenery meshes; an optional ``dome`` attribute).
        width, height: image size [pixels], 1..32768.
        device: Warp device (None: current).
        dome: a :class:`warpwater.io.usd_read.DomeSpec` (overrides ``scene.dome``).
        environment: a ready :class:`EnvironmentMap` (overrides dome and sky).
        sky_resolution: cubemap face size of the daylight sky.
        supersample: k: trace k x k rays per pixel (a (kW, kH) image, box-filtered to (W, H)) to
            anti-alias; the buffers then have the (kH, kW) size. 1 here (buffers pixel for pixel);
            the image writers (:func:`render_png`, ``warpwater render``, ``warpwater demo``) use
            :data:`DEFAULT_SUPERSAMPLE`.
        extend_to_horizon: join a grid water body to a flat skirt reaching
            :data:`HORIZON_RADIUS` (open water up to the horizon). None (default): only for open
            water, i.e. one grid body and no scenery meshes.
        water_optics: a :class:`~warpwater.io.water_optics.WaterOptics` over the first water
            body's authored optics (``warpwater render --water-optics/--absorption/--scattering``).
        **renderer_options: :class:`~warpwater.render.raytrace.Renderer` options (fresnel,
            specular, max_bounces, reflection, refraction, shadows, shininess, ambient,
            ray_epsilon, max_distance, wave_normals, volume, volume_steps, volume_seed).

    Attributes:
        notes: what was assumed (default camera / sun), one line each.
        render_scene: the :class:`RenderScene`; renderer: the :class:`Renderer`; camera.
    """

    def __init__(self, scene, width: int, height: int, device=None, *, dome=None,
                 environment: EnvironmentMap | None = None, sky_resolution: int = 64,
                 extend_to_horizon: bool | None = None, supersample: int = 1, water_optics=None,
                 **renderer_options):
        self.device = resolve_device(device)
        width = check_int("width", width, 1, 1 << 15)
        height = check_int("height", height, 1, 1 << 15)
        if not hasattr(scene, "water") or not hasattr(scene, "meshes"):
            raise WarpwaterError(f"scene must be a warpwater.scene.Scene, got {type(scene).__name__}")
        self.scene = scene
        self.notes: list[str] = []
        self.optics_note: str | None = None
        """The water optics defaults used (one line; not warned: ``warpwater render`` prints it), or None."""
        if water_optics is not None and not isinstance(water_optics, WaterOptics):
            raise WarpwaterError(f"water_optics must be a WaterOptics or None, got {type(water_optics).__name__}")
        self.passes: list = []
        """Frame passes applied in order after the ray tracer, each with
        ``apply(renderer, render_scene, camera, buffers, color) -> color`` (e.g.
        :class:`~warpwater.render.hybrid.ReflectionPass`)."""
        dev = self.device
        self.width, self.height = width, height
        self.supersample = check_int("supersample", supersample, 1, 16)
        k = self.supersample
        check_int("width * supersample", width * k, 1, 1 << 15)
        check_int("height * supersample", height * k, 1, 1 << 15)
        check_frame_memory(width, height, k, dev, renderer_options.get("schedule", "auto"))
        self.renderer = Renderer(width * k, height * k, dev, **renderer_options)
        self._color = wp.zeros((height, width), dtype=wp.vec3, device=dev) if k > 1 else None
        fps = float(check_positive("scene.fps", getattr(scene, "fps", 24.0)))
        if extend_to_horizon is None:  # open water: one grid body and no scenery
            extend_to_horizon = len(scene.water) == 1 and scene.water[0].rest_points is None and not scene.meshes
        self.water = _Water(scene.water, dev, extend=extend_to_horizon) if scene.water else None
        self.scenery = [Scenery(m, k, dev, fps) for k, m in enumerate(scene.meshes)]
        tracks = getattr(scene, "body_tracks", None) or {}
        for body in getattr(scene, "bodies", None) or []:
            track = tracks.get(body.prim_path)
            item = body_mesh_at_rest(body) if track is None else body_mesh_track(body, *track)
            self.scenery.append(Scenery(item, len(self.scenery), dev, fps))
        self.dry = dry_volume_scenery(getattr(scene, "bodies", None) or [], tracks, dev, fps)  # hull masking
        dome = dome if dome is not None else getattr(scene, "dome", None)
        # sun
        if scene.sun is not None:
            sun = sun_from_spec(scene.sun)
        elif dome is not None or environment is not None:
            sun = Sun(irradiance=0.0)
        else:
            sun = Sun.from_angles(**DEFAULT_SUN)
            self.notes.append(f"the scene has no sun (UsdLux.DistantLight); using a default one at "
                              f"{DEFAULT_SUN['elevation_deg']:g} deg elevation")
        self.sun = sun
        disc_sun = sun if max(sun.irradiance) > 0.0 else None
        # environment
        if environment is not None:
            if not isinstance(environment, EnvironmentMap):
                raise WarpwaterError(f"environment must be an EnvironmentMap, got {type(environment).__name__}")
            env = environment
        elif dome is not None:
            env = environment_from_dome(dome, disc_sun, dev)
        else:
            env = EnvironmentMap.daylight(sun, resolution=sky_resolution, sun_disc=disc_sun is not None, device=dev)
        self.environment = env
        # camera
        spec = scene.camera
        if spec is None:
            lo, hi = self._bounds()
            spec = _default_camera_spec(lo, hi)
            self.notes.append(f"the scene has no camera (UsdGeom.Camera); using a default one at "
                              f"({spec.position[0]:.3g}, {spec.position[1]:.3g}, {spec.position[2]:.3g}) looking at "
                              f"({spec.target[0]:.3g}, {spec.target[1]:.3g}, {spec.target[2]:.3g})")
        self.camera_spec = spec
        self.camera = camera_from_spec(spec, width * k, height * k)
        water = None
        if self.water is not None:
            body = self.scene.water[0]
            kwargs, self.optics_note = water_render_optics(getattr(body, "optics", None), body.material, env, sun,
                                                           override=water_optics)
            several = differing_optics([getattr(b, "optics", None) for b in self.scene.water],
                                       [b.prim_path for b in self.scene.water])
            if several:
                self.optics_note = several if self.optics_note is None else f"{self.optics_note}; {several}"
            if self.water.per_pixel:
                body = self.water.bodies[0]
                kwargs.update(model=body.model, rest=self.water.rest, local_to_world=body.local_to_world)
            water = RenderWater(self.water.mesh, self.water.normals, foam=self.water.foam, **kwargs)
        self.render_scene = RenderScene([s.scene_mesh for s in self.scenery], water, sun, env,
                                        dry_volumes=[DryVolume(s.scene_mesh.mesh, r) for s, r in self.dry])
        for note in self.notes:
            warnings.warn(note, stacklevel=2)

    def _bounds(self):
        if self.water is not None:
            return self.water.bounds()
        lo, hi = [], []
        for s in self.scenery:
            p = s.scene_mesh.mesh.points.numpy()
            lo.append(p.min(0))
            hi.append(p.max(0))
        if not lo:
            return np.array([-1.0, 0.0, -1.0]), np.array([1.0, 0.0, 1.0])
        return np.min(lo, axis=0).astype(np.float64), np.max(hi, axis=0).astype(np.float64)

    def update(self, t: float):
        """Move the water and animated scenery to time ``t`` [s] (no render)."""
        t = float(check_finite("t", t))
        if self.water is not None:
            self.water.update(t)
            if self.render_scene.water is not None:
                self.render_scene.water.time = t
        for s in self.scenery:
            s.update(t)
        for s, _ in self.dry:
            s.update(t)

    def render(self, t: float = 0.0, camera_in_water: bool | None = None, buffers: bool = True):
        """Render the frame at time ``t`` [s]; returns (linear RGB (H, W) vec3 wp.array, buffers dict).

        The arrays are the renderer's own, overwritten by the next call (copy to keep them).
        ``buffers=False`` skips the G-buffer pass when no screen-space pass needs it (the
        returned buffers other than ``color`` are then stale); the image is the same.
        """
        self.update(t)
        buffers = self.renderer.render(self.render_scene, self.camera, camera_in_water=camera_in_water,
                                       buffers=buffers or bool(self.passes))
        color = buffers["color"]
        for p in self.passes:  # screen-space / approximate techniques (render.hybrid, refraction_ss, caustics)
            color = p.apply(self.renderer, self.render_scene, self.camera, buffers, color)
        if self._color is None:
            return color, buffers
        bands.launch(box_downsample, (self.height, self.width), [color, self.supersample], [self._color], self.device)
        return self._color, buffers

    @classmethod
    def from_usd(cls, path, width: int, height: int, device=None, water_prim: str | None = None, **kwargs):
        """A renderer for a USD stage (water prims, camera, sun, dome light, scenery)."""
        scene, dome = load_render_scene(path, water_prim)
        renderer = cls(scene, width, height, device, dome=dome, **kwargs)
        from .spray_splat import attach_spray

        attach_spray(renderer, path, scene)  # a simulated stage's spray, splatted (issue 21)
        return renderer


def dry_volume_scenery(bodies, tracks, device, fps: float) -> list:
    """(Scenery, reach) of each body's dry volume (``render/dry_mask.py``), placed and tracked
    like the body."""
    out = []
    for body in bodies:
        spec = dry_spec(body)
        if spec is None:
            continue
        track = tracks.get(body.prim_path)
        item = body_mesh_at_rest(spec) if track is None else body_mesh_track(spec, *track)
        out.append((Scenery(item, len(out), device, fps), dry_reach(spec.vertices)))
    return out


def load_render_scene(path, water_prim: str | None = None):
    """(Scene, DomeSpec or None) of a USD stage: :func:`warpwater.load_scene` (water, scenery,
    UsdPhysics bodies with their time-sampled poses when the stage was simulated) plus the dome."""
    from ..scene import load_scene

    scene = load_scene(path, water_prim=water_prim)
    return scene, scene.dome


def render_scene(scene, t: float, width: int, height: int, device=None, buffers: bool = True, **renderer_options):
    """Render ``scene`` at time ``t`` [s]: (linear RGB (H, W) vec3 wp.array, buffers dict).

    One-shot wrapper of :class:`SceneRenderer` (build it once to render many frames);
    ``buffers`` as in :meth:`SceneRenderer.render`. ``renderer_options`` go to
    :class:`SceneRenderer` (Renderer options, ``dome``, ``environment``).
    """
    return SceneRenderer(scene, width, height, device, **renderer_options).render(t, buffers=buffers)


def render_png(scene, t: float, path, width: int = 480, height: int = 270, device=None, exposure: float = 1.0,
               supersample: int = DEFAULT_SUPERSAMPLE, **renderer_options) -> str:
    """Render ``scene`` at time ``t`` and write a tone-mapped sRGB PNG atomically; returns the path.

    (``warpwater demo`` writes demo.png with it, at ``supersample`` x ``supersample`` rays a pixel.)
    """
    from ..core import check_output_path

    check_output_path("png path", path)
    if os.path.splitext(os.fspath(path))[1].lower() != ".png":
        raise WarpwaterError(f"png path must end in .png, got {os.fspath(path)!r}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rgb, _ = render_scene(scene, t, width, height, device, buffers=False, supersample=supersample,
                              **renderer_options)
    return save_image(path, rgb, exposure=exposure)

"""Ray-traced water over ``wp.Mesh``: a buffers pass and a water-shading pass (survey II.D, II.E).

Scene (:class:`~warpwater.render.scene_data.RenderScene`): opaque triangle meshes (one ``wp.Mesh``
each, world space, with a constant :class:`~warpwater.render.scene_data.Material` or per-face
diffuse colours), one water surface (:class:`~warpwater.render.scene_data.RenderWater`:
a ``wp.Mesh`` whose points the caller updates and ``refit()``s, plus per-vertex normals pointing
out of the water), a :class:`~warpwater.render.environment.Sun` and an
:class:`~warpwater.render.environment.EnvironmentMap`.

:meth:`Renderer.render` launches, per pixel (no host readback):

1. **buffers**: the primary ray against the scene meshes (water excluded) and, separately,
   against the water mesh -> scene-without-water colour, depth, position, normal, material id,
   water mask/depth/position/normal/Fresnel and where the refracted ray lands
   (layout: docs/rendering.md).
2. **colour**: a path tree with an explicit stack (no recursion on the device). At each water
   hit the ray splits into a mirror-reflection ray (weight F) and a Snell refraction ray
   (weight (1 - F)(n_i / n_t)^2 in camera-ray terms, i.e. radiance crossing the interface is
   scaled by (n_t / n_i)^2 in the direction light travels; no refraction ray under total
   internal reflection). ``max_bounces`` caps the water interactions along a path; at the cap
   the reflected and refracted radiance are estimated from the environment (air side) or the
   in-scatter colour (water side). Segments travelled under water are attenuated by
   Beer-Lambert, T = exp(-sigma_a d) per channel, and gain in-scatter (1 - T) * scatter_color.
   The sun adds a specular lobe (GGX or normalised Blinn-Phong, with the chosen Fresnel
   F(v . h)) at air-side water hits; rays reflected off the water therefore see the
   environment *without* the sun disc, so the sun is not counted twice.

Diffuse shading (any opaque hit): L = emissive + albedo / pi * (E_sun + E_ambient), with a
shadow ray to the sun and E_ambient the environment's SH irradiance (no occlusion). A point
under the water (an upward ray meets the underside of the water mesh at height h) receives the
sun refracted through a flat interface, d_w = (l_x / n, cos t, l_z / n): beam irradiance
E_sun (1 - F(cos i)) cos i / cos t times exp(-sigma_a s) along the s metres to the surface,
with shadow rays under and above the surface; its ambient is scaled by exp(-sigma_a h).
Caustics are not modelled.

Water shading normals: with a wave model (``RenderWater.model``) the model's own normal at each
hit's rest point (:func:`~warpwater.render.render_passes.render_kernels`, per pixel, optionally
Newton-refined onto the model surface), else the interpolated vertex normals.

Limitations: scene meshes are world-space triangles with flat (face) normals and two-sided
shading (albedo and emission constant, per face, or textured through per-corner uvs);
reflection rays are mirror rays (roughness only widens the sun lobe); shadow rays ignore the
water surface above the water; one ray per pixel (supersample in
:class:`~warpwater.render.scene_adapter.SceneRenderer`).

Code: this module holds the :class:`Renderer` and its launch configuration (``BUFFERS_*``,
``WAVEFRONT_*``, read at every launch); the device structs are in ``scene_args``, ray queries
and the water interface in ``tracing``, surface and sun shading in ``shading``, the path-tree
nodes and wavefront queues and kernels in ``wavefront``, the per-water-shading kernels
(:func:`~warpwater.render.render_passes.render_kernels`) and vertex normals in
``render_passes``, the host-side scene (:class:`~warpwater.render.scene_data.RenderScene`,
``Material``, ``SceneMesh``, ``RenderWater``) in ``scene_data``.
"""

import warp as wp

from ..core import (
    WarpwaterError,
    check_choice,
    check_int,
    check_positive,
    check_range,
    resolve_device,
    with_max_registers,
)
from . import bands
from .camera import Camera, tile_launch_size
from .scene_args import FRESNEL_MODES, MAX_BOUNCES_LIMIT, SPECULAR_MODES, VOLUME_MODES, RenderOptions
from .scene_data import RenderScene
from .shaft_map import ShaftMap, shaft_map_region
from .volume import VOLUME_STATE_SIZE, prepare_volume
from .wavefront import (COUNT_LEVELS, COUNT_OVERFLOW, HitQueue, RayQueue, resolve_fixed, wavefront_shade,
                        wavefront_trace)

SCHEDULES = ("auto", "megakernel", "wavefront")
"""Colour-pass schedules: one thread per pixel walking its path tree ("megakernel"), or one
kernel launch per tree level over queues of rays plus one per level for the opaque hits
("wavefront": smaller kernels, coherent work per launch); "auto" = wavefront on CUDA devices,
megakernel on the CPU."""

BUFFER_NAMES = (
    "color", "scene_color", "depth", "position", "normal", "material_id",
    "water_mask", "water_depth", "water_position", "water_normal", "water_fresnel",
    "water_refracted_position", "water_refracted_distance",
)

VOLUME_MARCH_ROWS = 135
"""Rows of the reduced-resolution volumetric march by default (``volume_resolution`` None: k =
height // VOLUME_MARCH_ROWS in [1, 8]). H100, 1080p, the volume bench at 16 steps, CUDA graph:
traced at k = 8 adds 0.80 ms above / 0.57 ms under water with errors 5.4e-5 / 1.8e-2 against
traced at 256 steps and full resolution, where full-resolution traced adds 18.8 / 29.0 ms at
5.9e-5 / 2.7e-2 (the block-centre march averages the shafts' noise); k = 4: 1.89 / 1.43 ms."""

WAVEFRONT_BLOCK_DIM = 64
"""CUDA threads per block of the wavefront kernels (H100 sweep, ocean frame at 1080p, no
register cap: 2.94 / 2.59 / 2.56 ms at 256 / 128 / 64 threads)."""

WAVEFRONT_MAX_REGISTERS = 80
"""Register cap a thread of the wavefront kernels on CUDA (None: the compiler's choice, 92-108 on
sm_90; see ``warpwater.core.with_max_registers`` and examples/gpu_sweep.py). H100 sweep, ocean
frame at 1080p, 64 threads a block: 2.56 / 2.56 / 2.46 / 2.65 ms (CUDA graph) uncapped / 96 / 80
/ 64 registers."""

BUFFERS_BLOCK_DIM = 1024
"""CUDA threads per block of the buffers (G-buffer) pass (one block a ``BUFFERS_TILE`` of pixels):
larger blocks share BVH nodes in an SM's cache (H100, the bench ocean frame with the pass at 1080p,
CUDA graph: 6.19 / 5.36 / 4.54 ms at 128 / 256 / 512 threads uncapped, 4.14 at 1024 with 64
registers)."""

BUFFERS_TILE = (32, 32)
"""Pixel tile (rows, columns) a run of threads of the buffers pass covers, row-major inside
(``(1, 1)``: the image row-major); with 1024-thread blocks each block a 32 x 32 square. H100,
the frame with the pass at 1080p, CUDA graph: 4.14 / 4.03 / 4.13 / 4.07 ms row-major / 32 x 32 /
8 x 128 / 4 x 8 (at 256 threads, 96 registers: 4.92 row-major, 4.41 in 16 x 16 tiles)."""

BUFFERS_MAX_REGISTERS = 64
"""Register cap a thread of the buffers pass on CUDA (None: the compiler's choice, 104 on sm_90;
at most 65536 / BUFFERS_BLOCK_DIM, an SM's register file). H100 at 256 threads: 5.36 / 4.94 /
5.38 / 5.14 ms uncapped / 96 / 80 / 64; at 512: 4.54 / 4.55 / 4.53 / 4.90."""

WAVEFRONT_TILE = (16, 16)
"""Pixel tile (rows, columns) the camera rays of the wavefront schedule are launched in
(:func:`~warpwater.render.camera.tile_pixel`; ``(1, 1)``: row-major). Their hits are queued in
that order, so the later levels inherit it. H100 sweep, ocean frame at 1080p, 64 threads and 80
registers, CUDA graph: 2.46 ms row-major, 2.41 / 2.39 / 2.46 / 2.39 in 8 x 8 / 4 x 16 / 2 x 32 /
16 x 16 tiles."""

WAVEFRONT_QUEUE_FACTOR = 2
"""Ray-queue slots per pixel and level (a level holds at most twice the rays of the one before,
so max_bounces <= 1 never fills it; a child that finds it full gets its leaf estimate). The
hit queues hold max(slots, pixels): a level never has more hits than rays."""


# --------------------------------------------------------------------------------------------
# renderer


class Renderer:
    """Ray-traced water renderer with fixed image size and device.

    Args:
        width: image width W [pixels].
        height: image height H [pixels].
        device: Warp device (None: current).
        fresnel: "exact" (unpolarised dielectric Fresnel) or "schlick" (eq. 1-2 of the survey).
        specular: sun lobe "ggx", "blinn_phong" (eq. 3, energy-normalised) or "none".
        max_bounces: water-surface interactions per path, 0..7 (0: the primary water hit is
            estimated from the environment / in-scatter colour).
        reflection: trace reflection rays and add the sun's specular lobe.
        refraction: trace refraction rays.
        shadows: trace shadow rays to the sun.
        shininess: Blinn-Phong exponent p; None derives it from the water roughness,
            p = 2 / alpha^2 - 2.
        ambient: scale of the environment's irradiance on diffuse surfaces.
        ray_epsilon: relative origin offset of secondary rays, eps (1 + max |p_k|) [m].
        max_distance: ray length limit [m].
        wave_normals: shade water that has a wave model with the model's normal at each hit's
            rest point (per pixel); False uses the interpolated vertex normals.
        wave_refine: Newton steps (0..8) that move that rest point from the mesh hit towards
            the ray's intersection with the model's own surface (see
            :func:`~warpwater.render.render_passes.render_kernels`); 0 evaluates the normal at the
            rest point interpolated on the hit triangle.
        schedule: colour-pass schedule, "megakernel", "wavefront" or "auto" (wavefront on CUDA,
            megakernel on the CPU; see ``SCHEDULES``). Both trace the same path tree with the
            same device functions; the wavefront sums a pixel's contributions with atomic adds,
            so on a GPU the last bits of a pixel may vary run to run.
        volume: light scattered by the water along every underwater segment
            (:mod:`warpwater.render.volume`): "traced" (the default: ray-marched single
            scattering of sun and sky, the sun refracted through the current surface and
            shadowed, so god rays follow the waves), "shafts" (the same march, the sun's beam
            read from a light-space map of the surface built once per frame,
            :mod:`warpwater.render.shaft_map`: cheaper, blurred to the map's texels), "fog"
            (analytic single scattering under a flat surface, no shafts) or "deep" (the
            deep-water body colour). Water without a scattering coefficient (pure water, the
            default) shows its body colour in every mode, at no cost.
        volume_steps: samples per underwater segment of the "traced" and "shafts" modes, 1..1024.
        volume_seed: the traced samples' jitter pattern (the same seed gives the same image;
            vary it per frame to trade the fixed pattern for noise that averages out).
        volume_resolution: k, 1..16, or None (the default): k = height // 135 within [1, 8]
            (``VOLUME_MARCH_ROWS``: 8 at 1080p, 5 at 720p, 1 up to 269 rows). With k > 1 the
            first underwater segment of every camera path is marched ("traced" / "shafts")
            only at the centre pixel of each k x k block and
            carried to the others as the ratio march / analytic fog, interpolated, times their
            own fog (the fog a control variate); later segments (reflections under water) get
            the analytic fog. k x k times fewer samples, shafts blurred over k pixels, none in
            under-water reflections.
        shaft_map_resolution: texels a side of the "shafts" map, 2..4096 (its extent: 4 mean
            free paths of the water's clearest scattering channel about the camera plus the
            refracted sun's drift, at most 400 m; :func:`~warpwater.render.shaft_map.shaft_map_region`).
    """

    def __init__(self, width: int, height: int, device=None, *, fresnel: str = "exact", specular: str = "ggx",
                 max_bounces: int = 2, reflection: bool = True, refraction: bool = True, shadows: bool = True,
                 shininess: float | None = None, ambient: float = 1.0, ray_epsilon: float = 2.0e-5,
                 max_distance: float = 1.0e6, wave_normals: bool = True, wave_refine: int = 2,
                 schedule: str = "auto", volume: str = "traced", volume_steps: int = 16, volume_seed: int = 0,
                 shaft_map_resolution: int = 256, volume_resolution: int | None = None):
        self.device = resolve_device(device)
        check_choice("schedule", schedule, SCHEDULES)
        if schedule == "auto":
            schedule = "wavefront" if self.device.is_cuda else "megakernel"
        self.schedule = schedule
        """The colour pass's schedule ("megakernel" or "wavefront"; "auto" was resolved per device)."""
        self._wavefront = None
        self.width = check_int("width", width, 1, 1 << 15)
        self.height = check_int("height", height, 1, 1 << 15)
        opts = RenderOptions()
        opts.fresnel = FRESNEL_MODES[check_choice("fresnel", fresnel, FRESNEL_MODES)]
        opts.specular = SPECULAR_MODES[check_choice("specular", specular, SPECULAR_MODES)]
        opts.shininess = -1.0 if shininess is None else float(check_positive("shininess", shininess, allow_zero=True))
        opts.max_bounces = check_int("max_bounces", max_bounces, 0, MAX_BOUNCES_LIMIT)
        opts.reflection = int(bool(reflection))
        opts.refraction = int(bool(refraction))
        opts.shadows = int(bool(shadows))
        opts.ambient = float(check_positive("ambient", ambient, allow_zero=True))
        opts.ray_epsilon = float(check_range("ray_epsilon", ray_epsilon, 0.0, 1.0e-2, lo_open=True))
        opts.max_distance = float(check_range("max_distance", max_distance, 0.0, 1.0e30, lo_open=True))
        opts.wave_refine = check_int("wave_refine", wave_refine, 0, 8)
        self.volume = check_choice("volume", volume, VOLUME_MODES)
        opts.volume = VOLUME_MODES[self.volume]
        opts.volume_steps = check_int("volume_steps", volume_steps, 1, 1024)
        opts.volume_seed = check_int("volume_seed", volume_seed, 0, (1 << 31) - 1)
        self.shaft_map_resolution = check_int("shaft_map_resolution", shaft_map_resolution, 2, 4096)
        if volume_resolution is None:
            volume_resolution = max(1, min(8, self.height // VOLUME_MARCH_ROWS))
        opts.volume_resolution = check_int("volume_resolution", volume_resolution, 1, 16)
        self._volume_ratio = None
        self._shaft_map = None
        self.options = opts
        self.wave_normals = bool(wave_normals)
        shape = (self.height, self.width)
        dev = self.device
        self.buffers: dict[str, wp.array] = {
            "color": wp.zeros(shape, dtype=wp.vec3, device=dev),
            "scene_color": wp.zeros(shape, dtype=wp.vec3, device=dev),
            "depth": wp.zeros(shape, dtype=float, device=dev),
            "position": wp.zeros(shape, dtype=wp.vec3, device=dev),
            "normal": wp.zeros(shape, dtype=wp.vec3, device=dev),
            "material_id": wp.zeros(shape, dtype=wp.int32, device=dev),
            "water_mask": wp.zeros(shape, dtype=wp.int32, device=dev),
            "water_depth": wp.zeros(shape, dtype=float, device=dev),
            "water_position": wp.zeros(shape, dtype=wp.vec3, device=dev),
            "water_normal": wp.zeros(shape, dtype=wp.vec3, device=dev),
            "water_fresnel": wp.zeros(shape, dtype=float, device=dev),
            "water_refracted_position": wp.zeros(shape, dtype=wp.vec3, device=dev),
            "water_refracted_distance": wp.zeros(shape, dtype=float, device=dev),
        }
        """Output arrays, reused by every :meth:`render` (copy them to keep a frame)."""
        self._fixed = None
        self._camera_medium = wp.zeros(1, dtype=wp.int32, device=dev)
        self._volume_state = wp.zeros(VOLUME_STATE_SIZE, dtype=float, device=dev)

    def _wavefront_queues(self):
        """(two RayQueues, water HitQueue, opaque HitQueue, counters) of the wavefront schedule,
        allocated on first use."""
        if self._wavefront is None:
            pixels = self.width * self.height
            cap = max(1, int(WAVEFRONT_QUEUE_FACTOR * pixels))
            dev = self.device

            def arrays(struct, fields, n):
                for name, dtype in fields:
                    setattr(struct, name, wp.empty(n, dtype=dtype, device=dev))
                return struct

            ray = [("o", wp.vec3), ("d", wp.vec3), ("w", wp.vec3), ("pix", wp.int32), ("flags", wp.int32)]
            hit = ray + [("t", float), ("mesh", wp.int32), ("face", wp.int32), ("uv", wp.vec2), ("normal", wp.vec3)]
            self._wavefront = ((arrays(RayQueue(), ray, cap), arrays(RayQueue(), ray, cap)),
                               arrays(HitQueue(), hit, max(cap, pixels)), arrays(HitQueue(), hit, max(cap, pixels)),
                               wp.zeros(3 * COUNT_LEVELS + 1, dtype=wp.int32, device=dev))
        return self._wavefront

    def queue_overflow(self) -> int:
        """Rays (and opaque hits) the last wavefront frame could not queue (they got their leaf
        estimate instead); 0 for the megakernel schedule. Reads one counter back from the device."""
        if self._wavefront is None:
            return 0
        return int(self._wavefront[3].numpy()[COUNT_OVERFLOW])

    def render(self, scene: RenderScene, camera: Camera, camera_in_water: bool | None = None,
               buffers: bool = True) -> dict[str, wp.array]:
        """Render ``scene`` from ``camera``; returns :attr:`buffers` (device arrays, no readback).

        ``camera_in_water`` None decides per frame on the device (an upward ray from the camera
        meets the underside of the water mesh); True/False forces it. ``buffers=False`` skips
        the buffers pass (the G-buffer the screen-space passes read): only ``color`` is
        written, the other arrays keep their previous contents; the colour is the same.
        """
        if not isinstance(scene, RenderScene):
            raise WarpwaterError(f"scene must be a RenderScene, got {type(scene).__name__}")
        if not hasattr(camera, "tan_half_fov_x"):
            raise WarpwaterError(f"camera must be a Camera struct (make_camera), got {type(camera).__name__}")
        if camera.width != self.width or camera.height != self.height:
            raise WarpwaterError(f"camera is {camera.width}x{camera.height} pixels, the renderer "
                                 f"{self.width}x{self.height}; build both with the same size")
        if scene.environment is None:
            raise WarpwaterError("scene.environment must be an EnvironmentMap, got None "
                                 "(use EnvironmentMap.daylight(sun) or EnvironmentMap.constant())")
        if scene.environment.device != self.device:
            raise WarpwaterError(f"scene.environment lives on {scene.environment.device}, the renderer on {self.device}")
        dev = self.device
        args = scene.device_args(dev)
        args.volume_state = self._volume_state
        water = scene.water
        if self.volume == "shafts" and water is not None and max(water.scattering) > 0.0:
            if self._shaft_map is None:
                self._shaft_map = ShaftMap(self.shaft_map_resolution, dev)
            ext = [a + s for a, s in zip(water.absorption, water.scattering)]
            centre, half = shaft_map_region(ext, water.scattering, camera.position, scene.sun.direction, water.ior)
            self._shaft_map.attach(args, centre, half)
        kernels, wave, params = scene.wave_args(dev, self.wave_normals)
        env = scene.environment.struct(True)
        env_reflected = scene.environment.struct(False)
        b = self.buffers
        shape = (self.height, self.width)
        if self._shaft_map is not None and args.shaft_texels is self._shaft_map.texels:
            self._shaft_map.build(args, self.options)
        forced = -1 if camera_in_water is None else int(bool(camera_in_water))
        wp.launch(prepare_volume, dim=1, device=dev, inputs=[args, env, self.options, camera.position, forced],
                  outputs=[self._camera_medium, self._volume_state])
        k = self.options.volume_resolution
        if k > 1 and self.volume in ("traced", "shafts") and water is not None and max(water.scattering) > 0.0:
            low = (-(-self.height // k), -(-self.width // k))
            if self._volume_ratio is None or self._volume_ratio.shape != low:
                self._volume_ratio = wp.zeros(low, dtype=wp.vec3, device=dev)
            args.volume_ratio = self._volume_ratio
            args.volume_width = self.width
            bands.launch(kernels.volume_prepass, low, [camera, args, wave, params, self.options],
                         [self._volume_ratio], dev)
        if buffers:
            if dev.is_cuda and BUFFERS_BLOCK_DIM > 256 and (BUFFERS_MAX_REGISTERS or 256) * BUFFERS_BLOCK_DIM > 65536:
                raise WarpwaterError(f"BUFFERS_BLOCK_DIM {BUFFERS_BLOCK_DIM} needs BUFFERS_MAX_REGISTERS <= "
                                     f"{65536 // BUFFERS_BLOCK_DIM} (an SM holds 65536 registers), got "
                                     f"{BUFFERS_MAX_REGISTERS}")
            th, tw = BUFFERS_TILE
            k_buffers = with_max_registers(kernels.buffers, BUFFERS_MAX_REGISTERS, dev)
            bands.launch(k_buffers, tile_launch_size(*shape, th, tw),
                         [camera, args, wave, params, env, self.options, th, tw],
                         [b["scene_color"], b["depth"], b["position"], b["normal"], b["material_id"],
                          b["water_mask"], b["water_depth"], b["water_position"], b["water_normal"],
                          b["water_fresnel"], b["water_refracted_position"], b["water_refracted_distance"]],
                         dev, BUFFERS_BLOCK_DIM)
        common = [args, wave, params, env, env_reflected, self.options]
        if self.schedule == "megakernel":
            bands.launch(kernels.color, shape, [camera, *common, self._camera_medium], [b["color"]], dev)
            return b
        queues, water, opaque, counts = self._wavefront_queues()
        counts.zero_()
        acc = self._fixed_accumulator()
        pixels = shape[0] * shape[1]
        hit_cap = water.o.shape[0]
        bd = WAVEFRONT_BLOCK_DIM
        k_trace, k_water, k_shade = (with_max_registers(k, WAVEFRONT_MAX_REGISTERS, dev)
                                     for k in (wavefront_trace, kernels.wavefront_water, wavefront_shade))
        th, tw = WAVEFRONT_TILE
        for level in range(self.options.max_bounces + 1):
            rays = queues[level % 2]
            wp.launch(k_trace, dim=tile_launch_size(*shape, th, tw) if level == 0 else rays.o.shape[0], device=dev,
                      block_dim=bd, inputs=[camera, args, self.options, self._camera_medium, level, th, tw, rays,
                                            water, opaque, counts], outputs=[b["color"], acc])
            wp.launch(k_water, dim=pixels if level == 0 else hit_cap, device=dev, block_dim=bd,
                      inputs=[*common, level, self.width, water, queues[(level + 1) % 2], counts], outputs=[acc])
            wp.launch(k_shade, dim=pixels if level == 0 else hit_cap, device=dev, block_dim=bd,
                      inputs=[args, env, self.options, level, self.width, opaque, counts], outputs=[acc])
        wp.launch(resolve_fixed, dim=shape, device=dev, inputs=[acc], outputs=[b["color"]])
        return b

    def _fixed_accumulator(self) -> wp.array:
        """The wavefront schedule's int64 (H, W, 3) radiance accumulator (zero between frames:
        ``resolve_fixed`` clears it), allocated on first use."""
        if self._fixed is None:
            self._fixed = wp.zeros((self.height, self.width, 3), dtype=wp.int64, device=self.device)
        return self._fixed

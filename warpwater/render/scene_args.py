"""Device structs of the ray tracer (:mod:`warpwater.render.raytrace`): the scene
(:class:`SceneArgs`, assembled from a :class:`~warpwater.render.scene_data.RenderScene`), the
inputs of the per-pixel wave normal, the render options, a ray's closest hit and the water
interface it meets; and the option codes and ray-stack size they carry."""

import warp as wp

FRESNEL_MODES = {"exact": 0, "schlick": 1}
SPECULAR_MODES = {"ggx": 0, "blinn_phong": 1, "none": 2}
FRESNEL_SCHLICK = wp.constant(1)
SPECULAR_GGX = wp.constant(0)
SPECULAR_BLINN_PHONG = wp.constant(1)
VOLUME_MODES = {"deep": 0, "fog": 1, "shafts": 2, "traced": 3}
"""Underwater in-scatter (:mod:`warpwater.render.volume`): the deep-water body colour, analytic
single scattering under a flat surface, marched single scattering with the sun's beam from a
light-space map (cheap god rays), or with the beam traced per sample."""
VOLUME_FOG = wp.constant(1)
VOLUME_SHAFTS = wp.constant(2)
VOLUME_TRACED = wp.constant(3)

STACK_SIZE = 8
"""Ray stack slots per pixel; a depth-first split tree needs max_bounces + 1 of them."""
MAX_BOUNCES_LIMIT = STACK_SIZE - 1


@wp.struct
class ShaftTexel:
    """One texel of the shafts map (64 bytes: one cache line per lookup; :mod:`warpwater.render.shaft_map`)."""

    point: wp.vec3
    """Surface point P the texel's sun ray meets [m]."""
    direction: wp.vec3
    """Refracted beam direction r (down)."""
    base: float
    """(1 - F(cos i)) cos i / cos t, 0 where geometry above the water shadows P."""
    occ: float
    """Distance along r from P to the first opaque hit under the water (1e30: none; -1: no surface)."""
    focus_a: wp.vec4
    """A = dq/dX of :func:`~warpwater.render.sun_beam.focus_terms` (row-major)."""
    focus_qg: wp.vec4
    """(q, grad_y)."""


@wp.struct
class SceneArgs:
    """Device view of a :class:`~warpwater.render.scene_data.RenderScene` (assembled per render;
    arrays cached per device)."""

    mesh_ids: wp.array(dtype=wp.uint64)
    mesh_diffuse: wp.array(dtype=wp.vec3)
    mesh_emissive: wp.array(dtype=wp.vec3)
    mesh_face_offset: wp.array(dtype=wp.int32)
    face_diffuse: wp.array(dtype=wp.vec3)
    mesh_uv_offset: wp.array(dtype=wp.int32)
    """Per mesh: index of its first corner uv in ``corner_uv`` (-1: none); corner k of face f at off + 3 f + k."""
    corner_uv: wp.array(dtype=wp.vec2)
    mesh_diffuse_tex: wp.array(dtype=wp.int32)
    """Per mesh: texture index of the albedo (-1: constant / per-face albedo)."""
    mesh_emissive_tex: wp.array(dtype=wp.int32)
    tex_info: wp.array(dtype=wp.vec4i)
    """Per texture: (texel offset, width, height, wrap_s + 4 wrap_t)."""
    tex_scale: wp.array(dtype=wp.vec3)
    tex_bias: wp.array(dtype=wp.vec3)
    texels: wp.array(dtype=wp.vec3)
    mesh_count: int
    has_water: int
    water_id: wp.uint64
    water_indices: wp.array(dtype=wp.int32)
    water_normals: wp.array(dtype=wp.vec3)
    water_foam: wp.array(dtype=float)
    has_foam: int
    foam_albedo: wp.vec3
    water_ior: float
    water_absorption: wp.vec3
    """Extinction sigma_a + sigma_s per channel [1/m]: T = exp(-water_absorption d)."""
    water_scatter: wp.vec3
    """Deep-water in-scatter radiance L_s (:mod:`warpwater.render.water_optics`)."""
    water_sigma_s: wp.vec3
    """Scattering coefficient sigma_s per channel [1/m] (the volumetric modes)."""
    water_phase_g: float
    water_sky_trans: float
    """1 - F_bar: the share of a uniform sky's irradiance a flat surface lets in."""
    water_sky_mu: float
    """Mean cosine of that sky light under water (:func:`~warpwater.render.volume.sky_in_water`)."""
    water_sky_phase: wp.array2d(dtype=float)
    """The sky's cone-averaged phase function by optical depth and d_y (:func:`~warpwater.render.volume.sky_phase_table`)."""
    volume_state: wp.array(dtype=float)
    """Per frame, on the device: [water column above the camera, E_sky,d (RGB), camera under water]
    (:func:`~warpwater.render.volume.prepare_volume`)."""
    volume_ratio: wp.array2d(dtype=wp.vec3)
    """Reduced-resolution march / fog ratio of the primary underwater segments (``volume_resolution``)."""
    volume_width: int
    """Image width [px] of the renderer (to find a pixel's place in ``volume_ratio``)."""
    shaft_origin: wp.vec2
    """The shafts map (:mod:`warpwater.render.shaft_map`): min corner (x, z) [m], texel size, texels a side."""
    shaft_cell: float
    shaft_res: int
    shaft_texels: wp.array(dtype=ShaftTexel)
    water_roughness: float
    sun_direction: wp.vec3
    sun_irradiance: wp.vec3
    sun_angular_radius: float
    dry_count: int
    """Dry volumes (hull masking, :mod:`warpwater.render.dry_mask`): no water surface inside them."""
    dry_ids: wp.array(dtype=wp.uint64)
    """Their world-space closed meshes (refit per frame)."""
    dry_reach: wp.array(dtype=float)
    """Per dry volume: its bounding-box diagonal [m] (an inside point has a face within it)."""


@wp.struct
class WaterWaveArgs:
    """What the per-pixel wave normal needs besides the model's Params: the water mesh's rest
    points (one per vertex, in the frame of ``local_to_world``) and the time."""

    rest: wp.array(dtype=wp.vec3)
    local_to_world: wp.mat44
    """Column-vector convention (Warp's transform_point)."""
    t: float


@wp.struct
class NoWaveParams:
    """Placeholder Params of the static-water kernels (vertex normals, no wave model)."""

    unused: int


@wp.struct
class RenderOptions:
    fresnel: int
    specular: int
    shininess: float
    max_bounces: int
    reflection: int
    refraction: int
    shadows: int
    ambient: float
    ray_epsilon: float
    max_distance: float
    wave_refine: int
    volume: int
    """A code of VOLUME_MODES."""
    volume_steps: int
    volume_seed: int
    volume_resolution: int
    """k: the primary underwater segments are marched at 1/k of the image resolution per axis."""


@wp.struct
class Hit:
    """Closest hit: distance t [m], mesh index (-1 miss; 0 for the water), face, barycentrics, normal."""

    t: float
    mesh: int
    face: int
    u: float
    v: float
    normal: wp.vec3


@wp.struct
class Interface:
    """A ray meeting the water surface (all directions unit)."""

    p: wp.vec3
    """Hit point [m]."""
    n_water: wp.vec3
    """Interpolated shading normal, pointing out of the water."""
    n: wp.vec3
    """Shading normal on the incident side."""
    ng: wp.vec3
    """Geometric normal on the incident side."""
    entering: int
    """1 if the ray goes from air into water."""
    n1: float
    n2: float
    cos_i: float
    fresnel: float
    """Reflectance F (1 under total internal reflection)."""
    reflected: wp.vec3
    refracted: wp.vec3
    refract_ok: int

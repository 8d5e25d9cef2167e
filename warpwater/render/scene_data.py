"""Host-side scene of the ray tracer: materials, opaque meshes, the water surface and its optics,
and :class:`RenderScene`, which uploads them once per device and assembles the device
:class:`~warpwater.render.scene_args.SceneArgs` (and the water's shading kernels) per render."""

import functools
from dataclasses import dataclass, field

import numpy as np
import warp as wp

from ..core import WATER_IOR, WarpwaterError, check_finite, check_positive, check_range
from ..io.water_optics import PURE_WATER_ABSORPTION
from ..waves.base import WaveModel
from .dry_mask import device_arrays
from .environment import EnvironmentMap, Sun, _vec3
from .render_passes import compute_vertex_normals, render_kernels
from .scene_args import NoWaveParams, SceneArgs, ShaftTexel, WaterWaveArgs
from .texture import Texture
from .volume import VOLUME_STATE_SIZE, sky_in_water, sky_phase_table


def _no_shaft_texels(device) -> wp.array:
    """A 2 x 2 shafts map with no surface (occ -1), for scenes rendered without one."""
    t = ShaftTexel()
    t.occ = -1.0
    return wp.array([t] * 4, dtype=ShaftTexel, device=device)


@functools.cache
def sky_in_water_cached(ior: float) -> tuple[float, float]:
    return sky_in_water(ior)



@dataclass
class Material:
    """Lambertian material: linear-RGB ``diffuse`` albedo, ``emissive`` radiance [relative units].

    ``face_diffuse`` (optional, (F, 3)) overrides the albedo per triangle (e.g. a checkerboard,
    or USD ``displayColor`` with uniform interpolation). ``diffuse_texture`` /
    ``emissive_texture`` (:class:`~warpwater.render.texture.Texture`) override the albedo /
    emission, looked up at texture coordinates interpolated from ``face_uv`` ((F, 3, 2): the
    (s, t) of each triangle corner, USD convention, (0, 0) = bottom-left of the image).
    """

    diffuse: tuple = (0.8, 0.8, 0.8)
    emissive: tuple = (0.0, 0.0, 0.0)
    face_diffuse: np.ndarray | None = None
    diffuse_texture: Texture | None = None
    emissive_texture: Texture | None = None
    face_uv: np.ndarray | None = None

    def __post_init__(self):
        self.diffuse = _vec3("material diffuse", self.diffuse, nonneg=True)
        self.emissive = _vec3("material emissive", self.emissive, nonneg=True)
        if self.face_diffuse is not None:
            fd = check_positive("material face_diffuse", self.face_diffuse, allow_zero=True)
            if fd.ndim != 2 or fd.shape[1] != 3:
                raise WarpwaterError(f"material face_diffuse must have shape (F, 3), got {fd.shape}")
            self.face_diffuse = fd
        for name in ("diffuse_texture", "emissive_texture"):
            tex = getattr(self, name)
            if tex is not None and not isinstance(tex, Texture):
                raise WarpwaterError(f"material {name} must be a Texture or None, got {type(tex).__name__}")
        if self.face_uv is not None:
            uv = check_finite("material face_uv", self.face_uv)
            if uv.ndim != 3 or uv.shape[1:] != (3, 2):
                raise WarpwaterError(f"material face_uv must have shape (F, 3, 2), got {uv.shape}")
            self.face_uv = uv
        elif self.diffuse_texture is not None or self.emissive_texture is not None:
            raise WarpwaterError("a textured material needs face_uv (F, 3, 2) texture coordinates, got None")


@dataclass
class SceneMesh:
    """An opaque triangle mesh in world space [m] and its material."""

    mesh: wp.Mesh
    material: Material = field(default_factory=Material)
    name: str = ""


DEFAULT_SCATTER_COLOR = (0.002, 0.012, 0.022)
"""Deep-water in-scatter radiance of the default water (linear RGB): ``RenderWater.scatter_color``."""


@dataclass
class RenderWater:
    """The water surface and the water's optics.

    Attributes:
        mesh: ``wp.Mesh`` of the surface [m]; update ``mesh.points`` and call ``mesh.refit()``
            between renders.
        normals: per-vertex unit normals pointing out of the water (vec3, one per point); None
            computes area-weighted normals from the mesh every render (winding must be
            counter-clockwise seen from above).
        ior: refractive index of the water, in [1, 3] (1: an index-matched boundary, a medium
            without refraction or reflection).
        absorption: sigma_a per RGB channel [1/m]; the default is pure water at 600/550/460 nm
            (Pope & Fry 1997, :data:`warpwater.io.water_optics.PURE_WATER_ABSORPTION`).
        scattering: sigma_s per RGB channel [1/m]. Underwater segments of length d transmit
            T = exp(-(sigma_a + sigma_s) d) (the device's ``water_absorption`` is this extinction).
        phase_g: Henyey-Greenstein anisotropy in (-1, 1) of the volumetric modes
            (:mod:`warpwater.render.volume`); the deep-water in-scatter uses it through
            ``scatter_color`` (:mod:`warpwater.render.water_optics`).
        scatter_color: in-scattered radiance L_s of an infinitely deep water column (linear
            RGB); a segment adds (1 - T) L_s, unless a volumetric mode computes the in-scatter
            from ``scattering`` (:class:`~warpwater.render.raytrace.Renderer` ``volume``).
        roughness: perceptual roughness of the sun's specular lobe (alpha = roughness^2).
        model: the :class:`~warpwater.waves.WaveModel` that displaced the mesh, or None. With a
            model, shading normals are evaluated per hit from the model (see
            :func:`render_kernels`) at ``time``, from ``rest`` (one rest point per mesh vertex, in
            the frame of ``local_to_world``); ``normals`` are then used only to tell the two
            sides apart. Update ``time`` with the mesh.
        rest: wp.array of vec3 rest points (required with ``model``).
        local_to_world: 4x4 matrix of ``rest``'s frame, USD/Gf row-vector convention
            (p_world = [p, 1] M); None = identity.
        time: wave time t [s] of the current mesh.
        foam: per-vertex foam coverage in [0, 1] (float, one per point), e.g. a spectral ocean
            surface's ``WaterSurface.foam``; foam is shaded as a Lambertian layer of
            ``foam_albedo`` covering that fraction of the surface seen from above. None: no foam.
    """

    mesh: wp.Mesh
    normals: wp.array | None = None
    ior: float = WATER_IOR
    absorption: tuple = PURE_WATER_ABSORPTION
    scattering: tuple = (0.0, 0.0, 0.0)
    phase_g: float = 0.0
    scatter_color: tuple = DEFAULT_SCATTER_COLOR
    roughness: float = 0.1
    model: WaveModel | None = None
    rest: wp.array | None = None
    local_to_world: np.ndarray | None = None
    time: float = 0.0
    foam: wp.array | None = None
    foam_albedo: tuple = (0.8, 0.82, 0.84)

    def __post_init__(self):
        self.ior = float(check_range("water ior", self.ior, 1.0, 3.0))
        self.foam_albedo = _vec3("water foam_albedo", self.foam_albedo, nonneg=True)
        if max(self.foam_albedo) > 1.0:  # the Lambertian foam layer reflects at most what it receives
            raise WarpwaterError(f"water foam_albedo must be in [0, 1] per channel (energy conservation), "
                                 f"got {tuple(self.foam_albedo)}")
        self.absorption = _vec3("water absorption", self.absorption, nonneg=True)
        self.scattering = _vec3("water scattering", self.scattering, nonneg=True)
        self.phase_g = float(check_range("water phase_g", self.phase_g, -1.0, 1.0, lo_open=True, hi_open=True))
        self.scatter_color = _vec3("water scatter_color", self.scatter_color, nonneg=True)
        self.roughness = float(check_range("water roughness", self.roughness, 0.0, 1.0))
        if self.normals is not None:
            if not isinstance(self.normals, wp.array) or self.normals.dtype != wp.vec3:
                raise WarpwaterError(f"water normals must be a wp.array of vec3, got {type(self.normals).__name__}")
            if self.normals.shape[0] != self.mesh.points.shape[0]:
                raise WarpwaterError(f"water normals must have one entry per mesh point "
                                     f"({self.mesh.points.shape[0]}), got {self.normals.shape[0]}")
        if self.model is not None:
            if not isinstance(self.model, WaveModel):
                raise WarpwaterError(f"water model must be a WaveModel or None, got {type(self.model).__name__}")
            if not isinstance(self.rest, wp.array) or self.rest.dtype != wp.vec3 or \
                    self.rest.shape[0] != self.mesh.points.shape[0]:
                raise WarpwaterError(f"water rest must be a wp.array of vec3 with one rest point per mesh point "
                                     f"({self.mesh.points.shape[0]}) when a wave model is given, got {self.rest!r}")
        m = np.eye(4) if self.local_to_world is None else check_finite("water local_to_world", self.local_to_world)
        if m.shape != (4, 4):
            raise WarpwaterError(f"water local_to_world must be 4x4, got shape {m.shape}")
        self.local_to_world = m
        self.time = float(check_finite("water time", self.time))
        self._auto_normals = None


@dataclass
class RenderScene:
    """Everything :meth:`~warpwater.render.raytrace.Renderer.render` draws. ``meshes`` items may
    be (wp.Mesh, Material) pairs.

    Material arrays are uploaded once per device; call :meth:`notify_materials_changed` after
    editing ``meshes``. Water points, water normals and the sun are read every render.
    """

    meshes: list = field(default_factory=list)
    water: RenderWater | None = None
    sun: Sun = field(default_factory=Sun)
    environment: EnvironmentMap | None = None
    dry_volumes: list = field(default_factory=list)
    """:class:`~warpwater.render.dry_mask.DryVolume` items: no water surface is drawn inside them."""

    def __post_init__(self):
        items = []
        for k, m in enumerate(self.meshes):
            if isinstance(m, SceneMesh):
                items.append(m)
            elif isinstance(m, tuple) and len(m) == 2:
                items.append(SceneMesh(m[0], m[1]))
            else:
                raise WarpwaterError(f"meshes[{k}] must be a SceneMesh or a (wp.Mesh, Material) pair, got {m!r}")
            if not isinstance(items[-1].mesh, wp.Mesh):
                raise WarpwaterError(f"meshes[{k}].mesh must be a wp.Mesh, got {type(items[-1].mesh).__name__}")
            fd = items[-1].material.face_diffuse
            n_faces = items[-1].mesh.indices.shape[0] // 3
            if fd is not None and fd.shape[0] != n_faces:
                raise WarpwaterError(f"meshes[{k}] face_diffuse has {fd.shape[0]} rows; the mesh has {n_faces} faces")
            uv = items[-1].material.face_uv
            if uv is not None and uv.shape[0] != n_faces:
                raise WarpwaterError(f"meshes[{k}] face_uv has {uv.shape[0]} rows; the mesh has {n_faces} faces")
        self.meshes = items
        if not isinstance(self.sun, Sun):
            raise WarpwaterError(f"sun must be a Sun, got {type(self.sun).__name__}")
        self._cache: dict[str, dict] = {}
        self._sky_tables: dict[tuple, wp.array] = {}

    def notify_materials_changed(self):
        self._cache.clear()

    def _material_arrays(self, device) -> dict:
        key = str(device)
        if key not in self._cache:
            diffuse = np.array([m.material.diffuse for m in self.meshes] or [(0.0, 0.0, 0.0)], dtype=np.float32)
            emissive = np.array([m.material.emissive for m in self.meshes] or [(0.0, 0.0, 0.0)], dtype=np.float32)
            offsets, faces, total = [], [], 0
            for m in self.meshes:
                if m.material.face_diffuse is None:
                    offsets.append(-1)
                else:
                    offsets.append(total)
                    faces.append(m.material.face_diffuse)
                    total += m.material.face_diffuse.shape[0]
            face_diffuse = np.concatenate(faces).astype(np.float32) if faces else np.zeros((1, 3), np.float32)
            ids = np.array([m.mesh.id for m in self.meshes] or [0], dtype=np.uint64)
            # corner uvs and textures, concatenated
            uv_offsets, uvs, n_uv = [], [], 0
            tex_index, textures = {}, []
            diffuse_tex, emissive_tex = [], []

            def texture_id(tex):
                if tex is None:
                    return -1
                if id(tex) not in tex_index:
                    tex_index[id(tex)] = len(textures)
                    textures.append(tex)
                return tex_index[id(tex)]

            for m in self.meshes:
                mat = m.material
                if mat.face_uv is None:
                    uv_offsets.append(-1)
                else:
                    uv_offsets.append(n_uv)
                    uvs.append(mat.face_uv.reshape(-1, 2))
                    n_uv += uvs[-1].shape[0]
                diffuse_tex.append(texture_id(mat.diffuse_texture))
                emissive_tex.append(texture_id(mat.emissive_texture))
            info, texels, n_texels = [], [], 0
            for tex in textures:
                h, w = tex.image.shape[:2]
                info.append((n_texels, w, h, tex.wrap_code))
                texels.append(tex.image.reshape(-1, 3))
                n_texels += h * w
            corner_uv = np.concatenate(uvs).astype(np.float32) if uvs else np.zeros((1, 2), np.float32)
            texels = np.concatenate(texels).astype(np.float32) if texels else np.zeros((1, 3), np.float32)

            def i32(values):
                return wp.array(np.array(values or [-1], dtype=np.int32), dtype=wp.int32, device=device)

            self._cache[key] = {
                "uv_offset": i32(uv_offsets),
                "corner_uv": wp.array(corner_uv, dtype=wp.vec2, device=device),
                "diffuse_tex": i32(diffuse_tex),
                "emissive_tex": i32(emissive_tex),
                "tex_info": wp.array(np.array(info or [(0, 1, 1, 0)], dtype=np.int32), dtype=wp.vec4i, device=device),
                "tex_scale": wp.array(np.array([t.scale for t in textures] or [(1.0, 1.0, 1.0)], np.float32),
                                      dtype=wp.vec3, device=device),
                "tex_bias": wp.array(np.array([t.bias for t in textures] or [(0.0, 0.0, 0.0)], np.float32),
                                     dtype=wp.vec3, device=device),
                "texels": wp.array(texels, dtype=wp.vec3, device=device),
                "dummy_rest": wp.zeros(1, dtype=wp.vec3, device=device),
                "ids": wp.array(ids, dtype=wp.uint64, device=device),
                "diffuse": wp.array(diffuse, dtype=wp.vec3, device=device),
                "emissive": wp.array(emissive, dtype=wp.vec3, device=device),
                "offset": wp.array(np.array(offsets or [-1], dtype=np.int32), dtype=wp.int32, device=device),
                "face_diffuse": wp.array(face_diffuse, dtype=wp.vec3, device=device),
                "dummy_indices": wp.zeros(3, dtype=wp.int32, device=device),
                "dummy_normals": wp.zeros(1, dtype=wp.vec3, device=device),
                "dummy_foam": wp.zeros(1, dtype=float, device=device),
                "volume_state": wp.zeros(VOLUME_STATE_SIZE, dtype=float, device=device),
                "volume_ratio": wp.full((1, 1), wp.vec3(1.0), dtype=wp.vec3, device=device),
                "shaft_texels": _no_shaft_texels(device),
            }
        return self._cache[key]

    def _sky_phase(self, g: float, ior: float, device) -> wp.array:
        """The sky phase table on ``device`` (uploaded once per (g, ior, device))."""
        key = (float(g), float(ior), str(device))
        if key not in self._sky_tables:
            self._sky_tables[key] = wp.array(sky_phase_table(g, ior).astype(np.float32), dtype=float, device=device)
        return self._sky_tables[key]

    def device_args(self, device) -> SceneArgs:
        """Assemble the :class:`SceneArgs` struct on ``device`` (no host readback)."""
        for k, m in enumerate(self.meshes):
            if m.mesh.points.device != device:
                raise WarpwaterError(f"meshes[{k}] lives on {m.mesh.points.device}, the renderer on {device}; "
                                     f"build the mesh with device={device!s}")
        arrays = self._material_arrays(device)
        a = SceneArgs()
        a.mesh_ids = arrays["ids"]
        a.mesh_diffuse = arrays["diffuse"]
        a.mesh_emissive = arrays["emissive"]
        a.mesh_face_offset = arrays["offset"]
        a.face_diffuse = arrays["face_diffuse"]
        a.mesh_uv_offset = arrays["uv_offset"]
        a.corner_uv = arrays["corner_uv"]
        a.mesh_diffuse_tex = arrays["diffuse_tex"]
        a.mesh_emissive_tex = arrays["emissive_tex"]
        a.tex_info = arrays["tex_info"]
        a.tex_scale = arrays["tex_scale"]
        a.tex_bias = arrays["tex_bias"]
        a.texels = arrays["texels"]
        a.mesh_count = len(self.meshes)
        water = self.water
        if water is not None:
            if water.mesh.points.device != device:
                raise WarpwaterError(f"the water mesh lives on {water.mesh.points.device}, the renderer on {device}")
            normals = water.normals
            if normals is None:
                water._auto_normals = compute_vertex_normals(water.mesh, water._auto_normals)
                normals = water._auto_normals
            a.has_water = 1
            a.water_id = water.mesh.id
            a.water_indices = water.mesh.indices
            a.water_normals = normals
            if water.foam is not None:
                if water.foam.shape[0] != water.mesh.points.shape[0] or water.foam.device != device:
                    raise WarpwaterError(f"water foam must hold one float per mesh point ({water.mesh.points.shape[0]}) "
                                         f"on {device}, got shape {water.foam.shape} on {water.foam.device}")
                a.water_foam = water.foam
                a.has_foam = 1
            else:
                a.water_foam = arrays["dummy_foam"]
                a.has_foam = 0
            a.foam_albedo = wp.vec3(*water.foam_albedo)
            a.water_ior = water.ior
            a.water_absorption = wp.vec3(*(np.asarray(water.absorption, np.float64) +
                                           np.asarray(water.scattering, np.float64)))  # extinction
            a.water_scatter = wp.vec3(*water.scatter_color)
            a.water_sigma_s = wp.vec3(*water.scattering)
            a.water_phase_g = water.phase_g
            a.water_sky_trans, a.water_sky_mu = sky_in_water_cached(water.ior)
            a.water_sky_phase = self._sky_phase(water.phase_g, water.ior, device)
            a.water_roughness = water.roughness
        else:
            a.has_water = 0
            a.water_id = wp.uint64(0)
            a.water_indices = arrays["dummy_indices"]
            a.water_normals = arrays["dummy_normals"]
            a.water_foam = arrays["dummy_foam"]
            a.has_foam = 0
            a.foam_albedo = wp.vec3(0.0)
            a.water_ior = WATER_IOR
            a.water_absorption = wp.vec3(0.0)
            a.water_scatter = wp.vec3(0.0)
            a.water_sigma_s = wp.vec3(0.0)
            a.water_phase_g = 0.0
            a.water_sky_trans, a.water_sky_mu = sky_in_water_cached(WATER_IOR)
            a.water_sky_phase = self._sky_phase(0.0, WATER_IOR, device)
            a.water_roughness = 0.1
        a.volume_state = arrays["volume_state"]
        a.volume_ratio = arrays["volume_ratio"]
        a.volume_width = 1
        a.shaft_origin = wp.vec2(0.0)
        a.shaft_cell = 1.0
        a.shaft_res = 2
        a.shaft_texels = arrays["shaft_texels"]
        if "dry" not in arrays:  # hull masking (dry_mask.py); count 0: the tracer skips it
            arrays["dry"] = device_arrays(self.dry_volumes, device)
        a.dry_count, a.dry_ids, a.dry_reach = arrays["dry"]
        a.sun_direction = wp.vec3(*self.sun.direction)
        a.sun_irradiance = wp.vec3(*self.sun.irradiance)
        a.sun_angular_radius = self.sun.angular_radius
        return a

    def wave_args(self, device, wave_normals: bool = True):
        """(kernels, WaterWaveArgs, params) for the water's shading normals on ``device``.

        Per-pixel wave normals when the water has a model and ``wave_normals``; else the
        static (interpolated vertex normal) kernels.
        """
        arrays = self._material_arrays(device)
        w = WaterWaveArgs()
        w.rest = arrays["dummy_rest"]
        w.local_to_world = wp.mat44(*np.eye(4, dtype=np.float32).ravel())
        w.t = 0.0
        water = self.water
        if water is None or water.model is None or not wave_normals:
            p = NoWaveParams()
            p.unused = 0
            return render_kernels(None, None), w, p
        if water.rest.device != device:
            raise WarpwaterError(f"the water rest points live on {water.rest.device}, the renderer on {device}")
        w.rest = water.rest
        # Gf matrices are row-vector (p M); Warp's transform_point is column-vector (M p)
        w.local_to_world = wp.mat44(*np.asarray(water.local_to_world, np.float64).T.astype(np.float32).ravel())
        model = water.model
        w.t = model.kernel_time(water.time, device)  # local time; the model's phases are re-anchored
        return render_kernels(model.Params, model.sample), w, model.params(device)

"""Ray-traced water rendering over ``wp.Mesh`` (survey sections II.D-II.E).

``optics`` (Fresnel, Snell, specular lobes, Beer-Lambert as @wp.func) -> ``camera`` (USD-style
pinhole) -> ``environment`` (sun, daylight sky cubemap, lat-long maps) -> ``raytrace``
(buffers and water shading: the ``Renderer``; its scene in ``scene_data``, device code in
``scene_args``, ``tracing``, ``shading``, ``wavefront``, ``render_passes``) -> ``image`` (tone mapping, PNG/EXR/NPY); ``texture`` (image files,
UsdUVTexture sampling), ``scene_adapter`` (a :class:`warpwater.scene.Scene` or USD stage ->
frames) and ``cli`` (``warpwater render``); approximate passes over the buffers: ``ssr`` (screen-space
reflections; its march ``ssr_march``, depth pyramid ``hiz``), ``reflection_passes`` (probe and
ray-traced reflection, compositing, error metrics), ``screen_buffers`` (buffer checks), ``planar``,
``probes`` (cubemaps / reflection probes), ``hybrid``, ``refraction_ss``, ``caustics``. Buffer layout: docs/rendering.md.
"""

from .camera import (
    Camera as Camera,
    camera_project as camera_project,
    camera_ray as camera_ray,
    field_of_view as field_of_view,
    make_camera as make_camera,
    make_camera_from_transform as make_camera_from_transform,
)
from .environment import (
    Environment as Environment,
    EnvironmentMap as EnvironmentMap,
    Sun as Sun,
    environment_irradiance as environment_irradiance,
    environment_lookup as environment_lookup,
)
from .image import (
    save_exr as save_exr,
    save_image as save_image,
    save_npy as save_npy,
    save_output as save_output,
    save_png as save_png,
    to_srgb8 as to_srgb8,
)
from .raytrace import BUFFER_NAMES as BUFFER_NAMES, Renderer as Renderer
from .render_passes import compute_vertex_normals as compute_vertex_normals, render_kernels as render_kernels
from .scene_data import (
    Material as Material,
    RenderScene as RenderScene,
    SceneMesh as SceneMesh,
    RenderWater as RenderWater,
)
from .scene_adapter import (
    SceneRenderer as SceneRenderer,
    load_render_scene as load_render_scene,
    render_png as render_png,
    render_scene as render_scene,
)
from .texture import Texture as Texture, load_image as load_image
from .probes import ReflectionProbe as ReflectionProbe, probe_lookup as probe_lookup
from .ssr import SSRSettings as SSRSettings, screen_space_reflections as screen_space_reflections
from .reflection_passes import (
    composite_reflection as composite_reflection,
    image_errors as image_errors,
    probe_reflection as probe_reflection,
    traced_reflection as traced_reflection,
)
from .planar import PlanarReflection as PlanarReflection, mirror_camera as mirror_camera
from .hybrid import REFLECTION_TECHNIQUES as REFLECTION_TECHNIQUES, ReflectionPass as ReflectionPass
from .refraction_ss import ScreenSpaceRefraction as ScreenSpaceRefraction, traced_refraction as traced_refraction
from .caustics import CausticsMap as CausticsMap, CausticsTexture as CausticsTexture

__all__ = [
    "BUFFER_NAMES", "Camera", "Environment", "EnvironmentMap", "Material", "RenderScene", "Renderer",
    "SceneMesh", "SceneRenderer", "Sun", "RenderWater", "Texture", "camera_project", "camera_ray",
    "compute_vertex_normals", "environment_irradiance", "environment_lookup", "field_of_view", "load_image",
    "load_render_scene", "make_camera", "make_camera_from_transform", "render_kernels", "render_png",
    "render_scene", "save_exr", "save_image", "save_npy", "save_output", "save_png", "to_srgb8",
    "CausticsMap", "CausticsTexture", "PlanarReflection", "REFLECTION_TECHNIQUES", "ReflectionPass", "ReflectionProbe",
    "SSRSettings", "ScreenSpaceRefraction", "composite_reflection", "image_errors", "mirror_camera", "probe_lookup",
    "probe_reflection", "screen_space_reflections", "traced_reflection", "traced_refraction",
]

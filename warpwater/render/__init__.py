"""Ray-traced water rendering over ``wp.Mesh`` (survey sections II.D-II.E).

``optics`` (Fresnel, Snell, specular lobes, Beer-Lambert as @wp.func) -> ``camera`` (USD-style
pinhole) -> ``environment`` (sun, daylight sky cubemap, lat-long maps) -> ``raytrace``
(buffers and water shading) -> ``image`` (tone mapping, PNG/NPY). Buffer layout:
docs/rendering.md.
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
from .image import save_image as save_image, save_npy as save_npy, save_png as save_png, to_srgb8 as to_srgb8
from .raytrace import (
    BUFFER_NAMES as BUFFER_NAMES,
    Material as Material,
    RenderScene as RenderScene,
    Renderer as Renderer,
    SceneMesh as SceneMesh,
    RenderWater as RenderWater,
    compute_vertex_normals as compute_vertex_normals,
)

__all__ = [
    "BUFFER_NAMES", "Camera", "Environment", "EnvironmentMap", "Material", "RenderScene", "Renderer",
    "SceneMesh", "Sun", "RenderWater", "camera_project", "camera_ray", "compute_vertex_normals",
    "environment_irradiance", "environment_lookup", "field_of_view", "make_camera",
    "make_camera_from_transform", "save_image", "save_npy", "save_png", "to_srgb8",
]

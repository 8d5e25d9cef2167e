"""Shading inputs a reader takes from a stage: the bound UsdPreviewSurface's values, the
UsdUVTexture shaders feeding it, and dome lights (with their texture files).

Texture and dome files resolve through USD's asset resolver relative to the layer that authors
them (:func:`warpwater.io.usd_stage.resolve_asset`). ``pxr`` is imported inside functions only.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core import WarpwaterError
from .usd_conventions import WaterMaterial
from .usd_stage import resolve_asset

@dataclass
class TextureSpec:
    """A ``UsdUVTexture`` shader feeding a UsdPreviewSurface colour input."""

    file: str
    """The file, resolved by USD's asset resolver relative to the layer that authors
    ``inputs:file`` (or, when it does not resolve, the authored path anchored to that layer's
    folder; the file may be missing: renderers report that)."""
    shader: str
    """Prim path of the UsdUVTexture shader."""
    authored: str = ""
    """``inputs:file`` as authored."""
    wrap_s: str = "useMetadata"
    wrap_t: str = "useMetadata"
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """rgb of ``inputs:scale`` (fallback (1, 1, 1, 1))."""
    bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """rgb of ``inputs:bias`` (fallback (0, 0, 0, 0))."""
    color_space: str = "auto"
    """``inputs:sourceColorSpace``: "auto", "sRGB" or "raw"."""
    channel: str = "rgb"
    """The texture output connected: "rgb", or one of "r", "g", "b", "a" (broadcast to RGB)."""
    varname: str = "st"
    """The texture-coordinate primvar (UsdPrimvarReader_float2 ``inputs:varname``)."""


@dataclass
class DomeSpec:
    """A ``UsdLux.DomeLight`` (environment light)."""

    path: str
    texture_file: str | None
    """``inputs:texture:file`` resolved relative to the layer that authors it (anchored to that
    layer's folder if it does not resolve), or None when no texture is authored (a uniform dome
    of ``color``)."""
    texture_format: str = "automatic"
    """``inputs:texture:format``; "automatic" and "latlong" read as OpenEXR lat-long maps."""
    intensity: float = 1.0
    exposure: float = 0.0
    """Radiance = color * intensity * 2^exposure * texel."""
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    local_to_world: np.ndarray = field(default_factory=lambda: np.eye(4))
    """(4, 4) float64 rotation, world = [d, 0] @ local_to_world for a dome direction d in the
    lat-long map's frame (its pole along +Y): the light's world transform turned into
    warpwater's axes, after the pole turn (DomeLight: the light's +Y; DomeLight_1 ``poleAxis``:
    "Y", "Z", or "scene" (the default) = the stage's up axis)."""


# UsdPreviewSurface input -> (WaterMaterial field, the input's fallback in the UsdPreviewSurface spec)
_PREVIEW_INPUTS = {"diffuseColor": ("color", (0.18, 0.18, 0.18)), "ior": ("ior", 1.5), "opacity": ("opacity", 1.0),
                   "roughness": ("roughness", 0.5), "metallic": ("metallic", 0.0)}


def preview_surface_inputs(prim) -> dict | None:
    """Authored values of the bound UsdPreviewSurface's inputs {name: value}, None if none is bound."""
    from pxr import UsdShade

    material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
    if not material:
        return None
    shader = material.ComputeSurfaceSource()[0]
    if not shader or shader.GetIdAttr().Get() != "UsdPreviewSurface":
        return None
    values = {}
    for name in _PREVIEW_INPUTS:
        inp = shader.GetInput(name)
        value = inp.Get() if inp else None  # a connected (textured) input has no value here
        if value is not None:
            values[name] = tuple(float(c) for c in value) if name == "diffuseColor" else float(value)
    return values


def water_material(prim) -> WaterMaterial | None:
    values = preview_surface_inputs(prim)
    if values is None:
        return None
    return WaterMaterial(**{field_name: values.get(name, fallback)
                            for name, (field_name, fallback) in _PREVIEW_INPUTS.items()})


def bound_color(prim) -> tuple[float, float, float]:
    from pxr import UsdGeom

    values = preview_surface_inputs(prim)
    if values and "diffuseColor" in values:
        return values["diffuseColor"]
    dc = UsdGeom.Gprim(prim).GetDisplayColorAttr().Get()
    if dc is not None and len(dc):
        return tuple(float(c) for c in dc[0])
    return (0.5, 0.5, 0.5)


def bound_preview_surface(prim):
    """The bound material's UsdPreviewSurface shader, or None."""
    from pxr import UsdShade

    material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
    if not material:
        return None
    shader = material.ComputeSurfaceSource()[0]
    if not shader or shader.GetIdAttr().Get() != "UsdPreviewSurface":
        return None
    return shader


def rgb_of(value, fallback):
    if value is None:
        return fallback
    return tuple(float(c) for c in tuple(value)[:3])


def uv_texture(inp, where) -> TextureSpec | None:
    """The UsdUVTexture connected to a shader input, or None (not connected / another shader)."""
    from pxr import UsdShade

    if not inp or not inp.HasConnectedSource():
        return None
    info = inp.GetConnectedSources()[0][0]
    shader = UsdShade.Shader(info.source.GetPrim())
    if not shader or shader.GetIdAttr().Get() != "UsdUVTexture":
        return None
    spath = str(shader.GetPath())
    file_inp = shader.GetInput("file")
    asset = file_inp.Get() if file_inp else None
    if asset is None or not asset.path:
        raise WarpwaterError(f"{where}: UsdUVTexture {spath} has no inputs:file; author "
                             "'asset inputs:file = @texture.png@'")

    def token(name, default):
        i = shader.GetInput(name)
        v = i.Get() if i else None
        return str(v) if v else default

    varname = "st"
    st_inp = shader.GetInput("st")
    if st_inp and st_inp.HasConnectedSource():
        reader = UsdShade.Shader(st_inp.GetConnectedSources()[0][0].source.GetPrim())
        vn = reader.GetInput("varname") if reader else None
        if vn and vn.Get():
            varname = str(vn.Get())
    scale_inp, bias_inp = shader.GetInput("scale"), shader.GetInput("bias")
    return TextureSpec(file=resolve_asset(file_inp.GetAttr(), asset, f"{where}: UsdUVTexture {spath} inputs:file"),
                       shader=spath, authored=asset.path,
                       wrap_s=token("wrapS", "useMetadata"), wrap_t=token("wrapT", "useMetadata"),
                       scale=rgb_of(scale_inp.Get() if scale_inp else None, (1.0, 1.0, 1.0)),
                       bias=rgb_of(bias_inp.Get() if bias_inp else None, (0.0, 0.0, 0.0)),
                       color_space=token("sourceColorSpace", "auto"), channel=str(info.sourceName),
                       varname=varname)


_POLE_TO_Z = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
"""Row-vector turn taking the map's pole (+Y) onto +Z."""


def dome_spec(prim, units, world_matrix) -> DomeSpec:
    """A DomeLight or DomeLight_1 prim as a :class:`DomeSpec` (``world_matrix``: its stage matrix)."""
    from pxr import Usd, UsdLux

    is_v1 = not prim.IsA(UsdLux.DomeLight)
    light = UsdLux.DomeLight_1(prim) if is_v1 else UsdLux.DomeLight(prim)
    t = Usd.TimeCode.EarliestTime()
    attr = light.GetTextureFileAttr()
    asset = attr.Get(t)
    fmt = light.GetTextureFormatAttr().Get(t)
    where = f"dome light {prim.GetPath()} inputs:texture:file"
    pole = "Y"
    if is_v1:
        pole = str(light.GetPoleAxisAttr().Get(t) or "scene")
        pole = units.up_axis if pole == "scene" else pole
    m = np.asarray(world_matrix, dtype=np.float64).copy()
    m[3, :3] = 0.0
    m = m @ np.pad(units.rotation, ((0, 1), (0, 1)))
    m[3, 3] = 1.0
    if pole == "Z":
        m = _POLE_TO_Z @ m
    return DomeSpec(path=str(prim.GetPath()),
                    texture_file=resolve_asset(attr, asset, where) if asset is not None and asset.path else None,
                    texture_format=str(fmt) if fmt else "automatic",
                    intensity=float(light.GetIntensityAttr().Get(t)),
                    exposure=float(light.GetExposureAttr().Get(t)),
                    color=rgb_of(light.GetColorAttr().Get(t), (1.0, 1.0, 1.0)),
                    local_to_world=m)

"""Scene I/O: USD stages (``usd``). Importing this package does not import ``pxr``; the
functions import it when called, so usd-core is needed only to read or write files."""

from .usd import (
    CameraSpec as CameraSpec,
    MeshData as MeshData,
    SceneData as SceneData,
    StageWriter as StageWriter,
    SunSpec as SunSpec,
    WaterFrames as WaterFrames,
    WaterMaterial as WaterMaterial,
    WaterPrimData as WaterPrimData,
    build_water_model as build_water_model,
    read_scene as read_scene,
    read_water_frames as read_water_frames,
    validate_stage as validate_stage,
)

__all__ = [
    "CameraSpec",
    "MeshData",
    "SceneData",
    "StageWriter",
    "SunSpec",
    "WaterFrames",
    "WaterMaterial",
    "WaterPrimData",
    "build_water_model",
    "read_scene",
    "read_water_frames",
    "validate_stage",
]

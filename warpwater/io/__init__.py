"""Scene I/O: USD stages. Importing this package does not import ``pxr``; the functions import
it when called, so usd-core is needed only to read or write files.

Modules (no import circle: each imports only those above it):

* :mod:`.usd_conventions`: specs (camera, sun, water material), checks, ``warpwater:`` names
  and the Python <-> USD value mapping;
* :mod:`.usd_stage`: opening a stage with clean errors, its units and axes, asset paths,
  validation; :mod:`.usd_units`: the units of ``warpwater:`` attributes;
* :mod:`.usd_shading`, :mod:`.usd_read`, :mod:`.usd_physics`: the readers; :mod:`.usd_write`:
  the writer; :mod:`.water_optics`: the water's optical properties and presets; :mod:`.usd`: the conventions and stage helpers in one import.
"""

from .usd_conventions import (
    CameraSpec as CameraSpec,
    SunSpec as SunSpec,
    WaterMaterial as WaterMaterial,
)
from .usd_frames import WaterFrames as WaterFrames
from .usd_frames import read_water_frames as read_water_frames
from .usd_read import (
    MeshData as MeshData,
    SceneData as SceneData,
    WaterPrimData as WaterPrimData,
    build_water_model as build_water_model,
    read_scene as read_scene,
)
from .usd_stage import (
    StageUnits as StageUnits,
    open_stage as open_stage,
    stage_units as stage_units,
    validate_stage as validate_stage,
)
from .usd_write import StageWriter as StageWriter
from .water_optics import WaterOptics as WaterOptics

__all__ = [
    "CameraSpec",
    "MeshData",
    "SceneData",
    "StageUnits",
    "StageWriter",
    "SunSpec",
    "WaterFrames",
    "WaterMaterial",
    "WaterOptics",
    "WaterPrimData",
    "build_water_model",
    "open_stage",
    "read_scene",
    "read_water_frames",
    "stage_units",
    "validate_stage",
]

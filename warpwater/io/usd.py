"""USD conventions in one import: the specs, checks and attribute mapping of
:mod:`.usd_conventions` and the stage helpers of :mod:`.usd_stage`.

Stage conventions (see docs/usd-schema.md): warpwater writes ``upAxis = "Y"``,
``metersPerUnit = 1``, ``defaultPrim = /World`` (an Xform); the water surface is a
``UsdGeom.Mesh`` whose ``points``, ``normals`` and ``extent`` are time-sampled per frame; the wave
model's parameters are custom attributes ``warpwater:model`` (token) and ``warpwater:<name>``.
The readers accept Z-up and non-metre stages and convert them (:class:`StageUnits`).

This module re-exports conventions only, never the readers or the writer (which import it):
``warpwater.io`` is where :func:`read_scene`, :class:`StageWriter` and the rest are public.
"""

from .usd_conventions import (
    FILE_ATTRIBUTES,
    MODEL_ATTRIBUTE,
    NAMESPACE,
    STATIC_MODEL,
    SUPPORTED_PYTHON_TYPES,
    SUPPORTED_USD_TYPES,
    SURFACE_ATTRIBUTES,
    USD_EXTENSIONS,
    CameraSpec,
    SunSpec,
    WaterMaterial,
    check_camera,
    check_color,
    check_material,
    check_sun,
    check_unit_vec3,
    check_vec3,
    python_attribute_value,
    usd_attribute_value,
)
from .usd_stage import StageUnits, open_stage, stage_units, validate_stage

__all__ = [
    "FILE_ATTRIBUTES", "MODEL_ATTRIBUTE", "NAMESPACE", "STATIC_MODEL", "SUPPORTED_PYTHON_TYPES",
    "SUPPORTED_USD_TYPES", "SURFACE_ATTRIBUTES", "USD_EXTENSIONS", "CameraSpec", "StageUnits", "SunSpec",
    "WaterMaterial", "check_camera", "check_color", "check_material", "check_sun", "check_unit_vec3",
    "check_vec3", "open_stage", "python_attribute_value", "stage_units", "usd_attribute_value", "validate_stage",
]

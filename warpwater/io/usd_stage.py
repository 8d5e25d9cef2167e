"""Opening a USD stage: clean errors, its units and axes, asset paths, and validation.

* :func:`open_stage`: a missing file, a syntax error, a layer that fails to open or a
  sublayer / reference / payload that does not resolve ends in one :class:`WarpwaterError`
  naming the file (and the line and column where USD reports one), without USD's C++ symbols.
* :class:`StageUnits` (:func:`stage_units`): the stage's ``upAxis``, ``metersPerUnit``,
  ``kilogramsPerUnit`` and ``timeCodesPerSecond``, and the stage-to-warpwater matrix
  S = R_up * metersPerUnit that every reader applies (warpwater works in Y-up metres, seconds).
* :func:`resolve_asset`: a file path authored in a layer, resolved through USD's asset resolver
  relative to that layer.
* :func:`validate_stage`: the applicable ``pxr.UsdValidation`` validators.

``pxr`` (usd-core) is imported inside functions only.
"""

from __future__ import annotations

import functools
import math
import os
import re
from dataclasses import dataclass

import numpy as np

from ..core import WarpwaterError

# --------------------------------------------------------------------------------------------
# USD messages without C++ symbols

_NAMESPACE_RE = re.compile(r"pxrInternal_v\d+_\d+(?:_\d+)?__pxrReserved__::")
_PARSE_RULE_RE = re.compile(r"parse error matching (?:\w+::)*(\w+)")
_FILE_LINE_RE = re.compile(r"(?P<file>[^\s:@<>]+):(?P<line>\d+):(?P<col>\d+): ")


def _words(camel: str) -> str:
    return re.sub(r"(?<=[a-z])(?=[A-Z])", " ", camel).lower()


def clean_usd_message(text: str) -> str:
    """One USD diagnostic as a plain sentence: C++ namespaces dropped, ``file:line:col:`` written
    as "file, line L, column C:", a parser rule as "syntax error (expected <rule in words>)"."""
    text = " ".join(str(text).split())
    text = _NAMESPACE_RE.sub("", text)
    text = _PARSE_RULE_RE.sub(lambda m: f"syntax error (expected {_words(m.group(1))})", text)
    text = _FILE_LINE_RE.sub(lambda m: f"{m.group('file')}, line {m.group('line')}, column {m.group('col')}: ", text)
    text = re.sub(r" \(instantiating stage on stage @[^@]*@ <0x[0-9a-f]+>\)", "", text)
    return re.sub(r"\s+([.;])$", r"\1", text.strip())


def _tf_messages(exc) -> list[str]:
    """Commentaries of the errors a Tf.ErrorException carries (redundant "Failed to open" dropped)."""
    msgs = [clean_usd_message(getattr(e, "commentary", e)) for e in (exc.args or (exc,))]
    detail = [m for m in msgs if not m.startswith("Failed to open layer")]
    return detail or msgs


def open_stage(path, name: str = "path", strict: bool = True):
    """Open a USD file as a stage, or raise one WarpwaterError naming the file.

    Refused: a missing file or folder; a file USD cannot parse (the message gives the line and
    column); a sublayer, reference or payload that does not resolve or fails to open (USD only
    warns and composes without it). USD's own diagnostics from the opening are not printed.
    With ``strict=False`` a stage with composition errors is returned (for :func:`validate_stage`,
    whose validators report them).
    """
    from pxr import Sdf, Tf, Usd

    path = os.fspath(path)
    if not os.path.isfile(path):
        what = "is a folder, not a USD file" if os.path.isdir(path) else "does not exist"
        raise WarpwaterError(f"{name} {path!r} {what}")
    # Sdf caches open layers by path: refresh a clean cached copy in case the file was replaced
    layer = Sdf.Layer.Find(path)
    if layer and not layer.dirty:
        try:
            layer.Reload()
        except Tf.ErrorException as exc:
            raise WarpwaterError(f"{name} {path!r} could not be read as a USD stage: "
                                 f"{'; '.join(_tf_messages(exc))}") from None
    with Tf.DiagnosticTrap() as trap:
        try:
            stage = Usd.Stage.Open(path)
        except Tf.ErrorException as exc:
            trap.Clear()
            raise WarpwaterError(f"{name} {path!r} could not be read as a USD stage: "
                                 f"{'; '.join(_tf_messages(exc))}") from None
        if stage is None:
            trap.Clear()
            raise WarpwaterError(f"{name} {path!r} could not be read as a USD stage")
        errors = [re.sub(r"(; skipping)?\.?$", "", clean_usd_message(str(e))) for e in stage.GetCompositionErrors()]
        trap.Clear()
        if errors and strict:
            shown = "; ".join(errors[:5]) + (f"; and {len(errors) - 5} more" if len(errors) > 5 else "")
            raise WarpwaterError(f"{name} {path!r}: the stage does not compose: {shown}")
    return stage


# --------------------------------------------------------------------------------------------
# units and axes

_Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
"""Row-vector rotation p_yup = p_zup @ R: (x, y, z) -> (x, z, -y) (a -90 deg turn about +X)."""


@dataclass(frozen=True)
class StageUnits:
    """A stage's axes and units, and their conversion to warpwater's (Y up, metres, kilograms).

    World matrices convert as M_ww = M_stage S with S = R_up * metersPerUnit (row vectors,
    p_ww = p_stage S); R_up is the identity for a Y-up stage and (x, y, z) -> (x, z, -y) for
    a Z-up one. A local frame (mesh points) is re-expressed in warpwater axes and metres:
    p' = p A, M' = A^-1 M S with A = S's 3x3, so that p' M' = p M S.
    """

    path: str
    up_axis: str = "Y"
    meters_per_unit: float = 1.0
    kilograms_per_unit: float = 1.0
    time_codes_per_second: float = 24.0
    frames_per_second: float = 24.0

    @property
    def rotation(self) -> np.ndarray:
        """R_up (3, 3), row-vector convention."""
        return _Z_UP_TO_Y_UP.copy() if self.up_axis == "Z" else np.eye(3)

    @property
    def linear(self) -> np.ndarray:
        """A = R_up * metersPerUnit (3, 3)."""
        return self.rotation * self.meters_per_unit

    @property
    def to_warpwater(self) -> np.ndarray:
        """S (4, 4), row-vector: [p_ww, 1] = [p_stage, 1] @ S."""
        s = np.eye(4)
        s[:3, :3] = self.linear
        return s

    @property
    def is_warpwater(self) -> bool:
        """True for a Y-up metre stage (every conversion is the identity)."""
        return self.up_axis == "Y" and self.meters_per_unit == 1.0

    def world(self, m) -> np.ndarray:
        """A stage world matrix (4, 4) in warpwater's world: M S."""
        m = np.asarray(m, dtype=np.float64)
        return m if self.is_warpwater else m @ self.to_warpwater

    def frame(self, m) -> np.ndarray:
        """A local frame's world matrix for points converted by :meth:`points`: A^-1 M S."""
        m = np.asarray(m, dtype=np.float64)
        if self.is_warpwater:
            return m
        inv = np.eye(4)
        inv[:3, :3] = np.linalg.inv(self.linear)
        return inv @ m @ self.to_warpwater

    def points(self, p, dtype=np.float32):
        """Local points (..., 3) in warpwater axes and metres: p A."""
        if p is None or self.is_warpwater:
            return p
        return (np.asarray(p, dtype=np.float64) @ self.linear).astype(dtype)

    def vectors(self, v, dtype=np.float32):
        """Unit vectors (normals) (..., 3) turned into warpwater axes: v R_up."""
        if v is None or self.up_axis == "Y":
            return v
        return (np.asarray(v, dtype=np.float64) @ self.rotation).astype(dtype)

    def describe(self) -> str:
        return (f"upAxis = {self.up_axis!r}, metersPerUnit = {self.meters_per_unit:g}, "
                f"kilogramsPerUnit = {self.kilograms_per_unit:g}")


def _positive_metadata(path: str, key: str, value) -> float:
    v = float(value)
    if not math.isfinite(v) or v <= 0.0:
        raise WarpwaterError(f"{path!r}: stage metadata {key} must be a finite number > 0, got {value!r}")
    return v


def stage_units(stage, path: str | None = None) -> StageUnits:
    """The :class:`StageUnits` of a stage, or a WarpwaterError for metadata warpwater cannot honour.

    Refused: ``upAxis`` other than "Y" or "Z"; an unauthored ``metersPerUnit`` (USD's fallback
    is centimetres, which a hand-written metre scene would silently shrink to); a non-positive
    ``metersPerUnit``, ``kilogramsPerUnit`` or ``timeCodesPerSecond``; a sublayer or referenced
    layer that authors another ``upAxis`` or ``metersPerUnit`` than the stage (USD composes
    layers without converting units). An unauthored ``upAxis`` is USD's fallback (Y).
    """
    from pxr import UsdGeom, UsdPhysics

    path = path or stage.GetRootLayer().identifier
    if stage.HasAuthoredMetadata("upAxis"):
        up = str(stage.GetMetadata("upAxis"))
    else:
        up = str(UsdGeom.GetFallbackUpAxis())
    if up not in ("Y", "Z"):
        raise WarpwaterError(f"{path!r}: stage metadata upAxis must be \"Y\" or \"Z\", got {up!r}")
    if not stage.HasAuthoredMetadata("metersPerUnit"):
        raise WarpwaterError(
            f"{path!r} does not author metersPerUnit; USD would read its lengths as centimetres "
            "(its fallback 0.01). Author the unit in the layer's metadata, e.g. 'metersPerUnit = 1' for "
            "metres (warpwater's convention) or 0.01 for centimetres")
    mpu = _positive_metadata(path, "metersPerUnit", stage.GetMetadata("metersPerUnit"))
    kgpu = _positive_metadata(path, "kilogramsPerUnit", UsdPhysics.GetStageKilogramsPerUnit(stage))
    tcps = _positive_metadata(path, "timeCodesPerSecond", stage.GetTimeCodesPerSecond())
    fps = _positive_metadata(path, "framesPerSecond", stage.GetFramesPerSecond())
    root = stage.GetRootLayer()
    for layer in stage.GetUsedLayers():
        if layer == root or layer == stage.GetSessionLayer() or layer.anonymous:
            continue
        info = layer.pseudoRoot
        for key, value in (("upAxis", up), ("metersPerUnit", mpu)):
            if info.HasInfo(key) and info.GetInfo(key) != value:
                raise WarpwaterError(
                    f"{path!r}: layer {layer.identifier!r} (a sublayer, reference or payload) authors "
                    f"{key} = {info.GetInfo(key)!r} but the stage has {key} = {value!r}; USD does not convert "
                    "between layers, so author that layer in the stage's units and axes")
    return StageUnits(path=path, up_axis=up, meters_per_unit=mpu, kilograms_per_unit=kgpu,
                      time_codes_per_second=tcps, frames_per_second=fps)


# --------------------------------------------------------------------------------------------
# asset paths


def _authoring_layer(attr):
    """The layer holding the strongest value opinion of an attribute, or None."""
    from pxr import Usd

    stack = attr.GetPropertyStack(Usd.TimeCode.Default())
    for spec in stack:
        if spec.HasDefaultValue() or spec.layer.GetNumTimeSamplesForPath(spec.path):
            return spec.layer
    return stack[0].layer if stack else None


def resolve_asset(attr, value, where: str) -> str:
    """The file an ``asset`` (``Sdf.AssetPath``) or file-path string value names.

    USD's asset resolver resolves it relative to the layer that authors the value (a texture in a
    referenced layer in another folder resolves next to that layer). A path that does not
    resolve comes back anchored to that layer's folder (the caller reports a missing file).
    Files inside ``.usdz`` packages are refused: warpwater's image and flow-map readers open
    plain files.
    """
    from pxr import Ar, Sdf

    authored = value.path if isinstance(value, Sdf.AssetPath) else str(value)
    resolved = value.resolvedPath if isinstance(value, Sdf.AssetPath) else ""
    if not authored:
        raise WarpwaterError(f"{where} is an empty file path")
    layer = _authoring_layer(attr)
    anchored = authored
    if layer is not None and not layer.anonymous and not os.path.isabs(authored) and layer.realPath:
        # "./x", "../x" and search-path style "x" alike: next to the layer
        anchored = os.path.join(os.path.dirname(layer.realPath), authored)
    if not resolved:
        found = Ar.GetResolver().Resolve(anchored)
        resolved = str(found) if found else ""
    result = resolved or anchored
    if Ar.IsPackageRelativePath(result):
        raise WarpwaterError(f"{where} names {authored!r} inside a package ({result}); warpwater reads "
                             "textures and flow maps from plain files only: extract the file next to the layer")
    return os.path.normpath(result) if os.path.isabs(result) else result


# --------------------------------------------------------------------------------------------
# validation


@functools.cache
def _validation_context():
    """A ValidationContext of every registered validator that applies to a plain layer stage.

    Excluded: the ``UsdzValidators`` (usdUtilsValidators: UsdzPackageValidator, RootPackageValidator,
    PackageEncapsulationValidator, FileExtensionValidator). They check zip alignment, compression
    and self-containment of .usdz packages, which a .usda/.usdc stage is not.
    Kept: UsdCoreValidators (composition errors, defaultPrim, schema attribute types), UsdGeom
    (upAxis/metersPerUnit metadata, no nested gprims, subsets), UsdShade (Sdr compliance of
    shader inputs, binding API applied, encapsulation), UsdLux, UsdSkel, UsdPhysics (they only
    fire on prims with their schemas) and usdUtilsValidators:MissingReferenceValidator
    (unresolvable asset paths).
    """
    from pxr import UsdValidation

    registry = UsdValidation.ValidationRegistry()
    validators = []
    for meta in registry.GetAllValidatorMetadata():
        if meta.isSuite or "UsdzValidators" in meta.GetKeywords():
            continue
        validator = registry.GetOrLoadValidatorByName(meta.name)
        if validator is not None:
            validators.append(validator)
    return UsdValidation.ValidationContext(validators)


def validate_stage(stage_or_path, include_warnings: bool = False):
    """Run the applicable ``pxr.UsdValidation`` validators over a stage (all time codes).

    Args:
        stage_or_path: a ``Usd.Stage`` or the path of a USD file.
        include_warnings: also return the validators' warnings.

    Returns:
        ``errors``: a list of messages such as
        ``"Error: (usdGeomValidators:StageMetadataChecker.MissingUpAxisMetadata) ..."``; an empty
        list means valid. With ``include_warnings``, the tuple ``(errors, warnings)``.
    """
    from pxr import Usd, UsdValidation

    if isinstance(stage_or_path, Usd.Stage):
        stage = stage_or_path
    else:
        stage = open_stage(stage_or_path, "stage_or_path", strict=False)
    results = _validation_context().Validate(stage)
    errors, warnings = [], []
    for res in results:
        kind = res.GetType()
        if kind == UsdValidation.ValidationErrorType.Error:
            errors.append(res.GetErrorAsString())
        elif kind == UsdValidation.ValidationErrorType.Warn:
            warnings.append(res.GetErrorAsString())
    return (errors, warnings) if include_warnings else errors

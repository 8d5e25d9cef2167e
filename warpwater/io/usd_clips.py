"""USD value clips for a simulated stage written in parts (``warpwater simulate --workers K``).

Layout of an output ``OUT.usda`` written with clips (``OUT.clips/`` beside it)::

    OUT.usda                      root layer: the stage metadata (up axis, units, fps, time range,
                                  defaultPrim), subLayers = [OUT.clips/static.usdc], and on /World
                                  the clip sets ("clips" metadata, UsdClipsAPI)
    OUT.clips/static.usdc         everything that is not time-sampled: meshes, camera, sun, the water
                                  prims' topology, UVs, materials, rest points (the untimed default of
                                  points), the bodies' prims with their first pose as default
    OUT.clips/water_NNNN.usdc     clip set "water": time samples of the water prims whose surface is
                                  a pure function of t, frames [a_c, a_c+1] of chunk c
    OUT.clips/state.usdc          clip set "state": time samples of everything that carries state
                                  from frame to frame (bodies, dynamic layers, the meshes they move)
    OUT.clips/<set>.manifest.usda the attributes each clip set provides (clipManifestAssetPath)

Why a sub-layer for the static part: clip opinions are weaker than every direct opinion of the
layer that authors the clip metadata, so an untimed default of ``points`` in the root layer would
hide the clips' time samples at every time; in a weaker sub-layer it is the value at the default
time only, as in a serial stage, whose one layer holds both (time samples win there).

Interpolation across chunks: at a time t in [a_c, a_c+1) USD reads clip c only (clipActive), so
clip c holds the samples of frames a_c .. a_c+1, the first frame of the next chunk included; a
time between the chunks' frames then interpolates between the same two samples as in the serial
stage. clipTimes is the identity (stage time = clip time): [(start, start), (end, end)], or one
pair for one frame (two equal pairs would mark a jump, which USD reports as an extra time sample
just before it).

Every file is written to a temporary name and renamed (``core.atomic_output``); the whole set is
made in a hidden staging folder and moved into place by :func:`commit` only when complete.
"""

from __future__ import annotations

import os
import shutil
import tempfile

from ..core import WarpwaterError, _reason, atomic_output, check_output_path

STATIC_NAME = "static.usdc"
STATE_NAME = "state.usdc"
WATER_SET, STATE_SET = "water", "state"
_SKIPPED_INFO = ("default", "timeSamples", "typeName", "variability")  # variability: its own field


def clip_folder(out_path: str) -> str:
    """The folder of an output's clips: ``OUT.usda`` -> ``OUT.clips`` beside it."""
    return os.path.splitext(os.path.abspath(os.fspath(out_path)))[0] + ".clips"


def chunk_name(c: int) -> str:
    return f"water_{c:04d}.usdc"


def check_clip_folder(out_path: str, name: str = "--out") -> str:
    """Refuse, before any work, an output whose clip folder cannot be made or replaced: a file of
    that name, or a folder this process cannot write into (its files are replaced); returns it."""
    check_output_path(name, out_path)
    folder = clip_folder(out_path)
    if os.path.lexists(folder) and not os.path.isdir(folder):
        raise WarpwaterError(f"{name} {out_path!r}: its clip folder {folder!r} exists and is not a folder; "
                             "remove it or choose another output name")
    if os.path.isdir(folder):
        try:  # a file made and removed: sees permissions, read-only mounts, as this process meets them
            fd, probe = tempfile.mkstemp(prefix=".ww-probe-", dir=folder)
            os.close(fd)
            os.remove(probe)
        except OSError as exc:
            raise WarpwaterError(f"{name} {out_path!r}: its clip folder {folder!r} is not writable "
                                 f"({_reason(exc)}); fix its permissions or choose another output name") from None
    return folder


def staging_folder(out_path: str) -> str:
    """A new hidden folder beside the output where the clip files are written until :func:`commit`."""
    full = os.path.abspath(os.fspath(out_path))
    parent = os.path.dirname(full)
    os.makedirs(parent, exist_ok=True)
    folder = tempfile.mkdtemp(prefix=f".ww-{os.path.basename(full)}-", suffix=".clips", dir=parent)
    mask = os.umask(0o22)
    os.umask(mask)
    os.chmod(folder, 0o777 & ~mask)  # as a folder made by os.makedirs (mkdtemp makes it 0700)
    return folder


def set_layer_time(layer, fps: float, start: float | None = None, end: float | None = None) -> None:
    """Author timeCodesPerSecond and framesPerSecond (every layer of the set the same, so USD
    scales no layer's times) and, when given, the time range."""
    layer.timeCodesPerSecond = float(fps)
    layer.framesPerSecond = float(fps)
    if start is not None:
        layer.startTimeCode, layer.endTimeCode = float(start), float(end)


def time_sample_layer(stage, fps: float, exclude=()):
    """(a new anonymous layer holding, as ``over`` specs, exactly the time samples of ``stage``'s
    root layer but those of the attribute paths in ``exclude``, declarations): each declaration is (attribute path, type name, uniform, info) where info
    is the attribute spec's metadata but its type, variability, default and time samples
    (interpolation, custom ...), which :func:`declare` authors in the static layer and the manifest."""
    from pxr import Sdf

    src = stage.GetRootLayer()
    dst = Sdf.Layer.CreateAnonymous(".usdc")
    set_layer_time(dst, fps)
    paths = []
    src.Traverse(Sdf.Path.absoluteRootPath,
                 lambda p: paths.append(p) if p.IsPropertyPath() and src.GetNumTimeSamplesForPath(p) else None)
    decls = []
    for path in sorted(p for p in paths if str(p) not in exclude):
        spec = src.GetAttributeAtPath(path)
        if spec is None:
            continue
        prim = Sdf.CreatePrimInLayer(dst, path.GetPrimPath())
        Sdf.AttributeSpec(prim, path.name, spec.typeName)
        for t in src.ListTimeSamplesForPath(path):
            dst.SetTimeSample(path, t, src.QueryTimeSample(path, t))
        info = {k: spec.GetInfo(k) for k in spec.ListInfoKeys() if k not in _SKIPPED_INFO}
        uniform = spec.variability == Sdf.VariabilityUniform
        decls.append((str(path), str(spec.typeName), uniform, info))  # plain Python: it travels back from Ray
    return dst, decls


def declare(layer, decls) -> None:
    """Author each declared attribute (type and metadata, no value) in ``layer`` where it is not yet."""
    from pxr import Sdf

    for path, type_name, uniform, info in decls:
        p = Sdf.Path(path)
        if layer.GetAttributeAtPath(p) is not None:
            continue
        prim = Sdf.CreatePrimInLayer(layer, p.GetPrimPath())
        spec = Sdf.AttributeSpec(prim, p.name, Sdf.ValueTypeNames.Find(type_name),
                                 Sdf.VariabilityUniform if uniform else Sdf.VariabilityVarying)
        for key, value in info.items():
            spec.SetInfo(key, value)


def export_layer(layer, path: str, name: str = "--out") -> str:
    """Write ``layer`` to ``path`` atomically (temporary file beside it, then renamed)."""
    from pxr import Tf

    with atomic_output(path, name) as tmp:
        try:
            ok = layer.Export(tmp)
        except Tf.ErrorException as exc:
            raise WarpwaterError(f"{name} {path!r}: USD export failed: {' '.join(str(exc).split())}") from None
        if not ok:
            raise WarpwaterError(f"{name} {path!r}: USD export failed")
    return path


def manifest_layer(decls, fps: float):
    """A clip manifest: an anonymous layer declaring every attribute the clips of one set provide."""
    from pxr import Sdf

    layer = Sdf.Layer.CreateAnonymous(".usda")
    set_layer_time(layer, fps)
    declare(layer, decls)
    return layer


def root_layer(static_layer, folder_name: str, clip_sets: dict, fps: float, start: float, end: float):
    """The root layer: ``static_layer``'s stage metadata, the static sub-layer and one clip set per
    entry of ``clip_sets`` (name -> (clip file names, their first frames, manifest file name)),
    anchored at /World, stronger sets first."""
    from pxr import Gf, Sdf, Vt

    root = Sdf.Layer.CreateAnonymous(".usda")
    for key in static_layer.pseudoRoot.ListInfoKeys():
        if key not in ("subLayers", "subLayerOffsets"):
            root.pseudoRoot.SetInfo(key, static_layer.pseudoRoot.GetInfo(key))
    set_layer_time(root, fps, start, end)
    root.subLayerPaths.append(f"./{folder_name}/{STATIC_NAME}")
    prim = Sdf.CreatePrimInLayer(root, "/World")  # an over; authored in Sdf, so no stage opens the clips yet
    clips = {}
    for name, (files, firsts, manifest) in clip_sets.items():
        clips[name] = {
            "assetPaths": Sdf.AssetPathArray([Sdf.AssetPath(f"./{folder_name}/{f}") for f in files]),
            "active": Vt.Vec2dArray([Gf.Vec2d(float(a), float(c)) for c, a in enumerate(firsts)]),
            "times": Vt.Vec2dArray([Gf.Vec2d(float(t), float(t)) for t in sorted({float(start), float(end)})]),
            "primPath": "/World",
            "manifestAssetPath": Sdf.AssetPath(f"./{folder_name}/{manifest}"),
        }
    prim.SetInfo("clips", clips)
    prim.SetInfo("clipSets", Sdf.StringListOp.Create(prependedItems=list(clip_sets)))
    return root


def commit(staging: str, out_path: str, root, name: str = "--out") -> str:
    """Move a complete clip set into place: the root layer to a temporary file beside ``out_path``,
    the old clip folder (if any) aside, ``staging`` onto the clip folder, the root onto
    ``out_path``, then the old folder removed. A failure before the last rename puts the old clip
    folder back (the old output stays as it was); returns ``out_path``."""
    folder = clip_folder(out_path)
    old, swapped = None, False
    try:
        with atomic_output(out_path, name) as tmp:
            if not root.Export(tmp):
                raise WarpwaterError(f"{name} {out_path!r}: USD export failed")
            if os.path.isdir(folder):
                old = tempfile.mkdtemp(prefix=".ww-old-", dir=os.path.dirname(folder))
                os.rmdir(old)
                os.rename(folder, old)
            os.rename(staging, folder)
            swapped = True
    except BaseException:
        if swapped:
            os.rename(folder, staging)
        if old is not None and not os.path.exists(folder):
            os.rename(old, folder)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    return out_path

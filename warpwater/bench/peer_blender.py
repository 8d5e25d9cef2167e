"""`warpwater bench --peer blender`: warpwater's FFT ocean beside Blender's Ocean modifier, same run.

Blender runs in a subprocess of an interpreter that has ``bpy`` (:file:`blender_ocean.py`):
``--peer-python PATH``, else ``$WARPWATER_BPY_PYTHON``, else this interpreter when it can import
``bpy``. bpy pins its own Python and numpy (bpy 4.5: Python 3.11, numpy 1.26), so it rarely
shares warpwater's interpreter. Without one the area is skipped with a one-line note.

Both sides build the same grid: an N x N FFT over a 256 m patch (one cascade), JONSWAP at 10 m/s
over 100 km of fetch, choppiness 1, and a mesh of (N + 1)^2 vertices spaced one texel apart
(Blender's ``GENERATE`` grid; warpwater's ``WaterSurface`` of the same size and resolution). The
spectra are alike, the seas are not the same realisation, so there is no error column.

Cases (speedup = Blender ms / warpwater ms, goals of issue 23 on the 2-core machine):

- ``frame_displacement`` N = 256: displacement only (Blender: normals and foam off; warpwater:
  ``outputs=("points",)``), goal >= 2x;
- ``frame_normals_foam`` N = 256 and 1024: with normals and foam (Blender: both on, foam written
  as a colour attribute; warpwater: points, normals, foam), goal >= 3x;
- ``usd_job`` N = 256: a whole 48-frame job written to USD, process start included: a fresh
  Blender process building the scene and running ``bpy.ops.wm.usd_export`` (defaults, animation
  on; it writes points and normals) against a fresh ``python -m warpwater simulate ... --write
  points,normals``; ms per frame = the process's wall time / frames, the best of the runs.
  Goal >= 1.5x. A one-frame job of each splits the fixed cost (``fixed_s``: start, scene, save)
  from the per-frame one (``per_frame_ms``).

Frame times are medians of per-frame wall times after warm-up (warpwater device-synchronised).
On a tree whose ``WaterSurface`` takes no ``outputs=`` (or whose CLI has no ``--write``) the full
update is timed and the row's ``note`` says so.
"""

import importlib.util
import inspect
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from ..core import WarpwaterError, resolve_device

PYTHON_ENV = "WARPWATER_BPY_PYTHON"
"""Environment variable naming the interpreter with ``bpy`` (when ``--peer-python`` is not given)."""

SIZE = 256.0
"""Patch side and mesh extent [m] on both sides."""
WIND, FETCH_KM, CHOPPINESS = 10.0, 100.0, 1.0
JOB_FRAMES, FPS = 48, 24.0
GOALS = {("frame_displacement", 256): 2.0, ("frame_normals_foam", 256): 3.0, ("frame_normals_foam", 1024): 3.0,
         ("usd_job", 256): 1.5}
"""Minimum speedup over Blender per (case, N), issue 23."""

SURFACE_OUTPUTS = {"frame_displacement": ("points",), "frame_normals_foam": ("points", "normals", "foam")}
BLENDER_OUTPUTS = {"frame_displacement": "displacement", "frame_normals_foam": "full"}
SCRIPT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "blender_ocean.py")
ERROR_METRIC = "none: timing only (same grid, extent and spectrum form; not the same sea)"


def find_bpy_python(python=None) -> tuple[str | None, str]:
    """(interpreter with bpy, how it was chosen) or (None, why not). An interpreter named by the
    option or the environment that cannot import bpy is an error, not a skip."""
    if python is None and os.environ.get(PYTHON_ENV, "").strip():
        python, origin = os.environ[PYTHON_ENV].strip(), f"${PYTHON_ENV}"
    else:
        origin = "--peer-python"
    if python is None:
        if importlib.util.find_spec("bpy") is not None:
            return sys.executable, "this interpreter"
        return None, (f"bpy is not importable here; install bpy (e.g. `python3.11 -m venv /tmp/venv-bpy && "
                      f"/tmp/venv-bpy/bin/pip install 'bpy==4.5.*'`) and pass --peer-python or set {PYTHON_ENV}")
    exe = shutil.which(python) or python
    try:
        probe = subprocess.run([exe, "-c", "import bpy; print(bpy.app.version_string)"], capture_output=True,
                               text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise WarpwaterError(f"{origin} {python!r} cannot be run: {exc}") from None
    if probe.returncode != 0:
        last = (probe.stderr.strip().splitlines() or ["no output"])[-1]
        raise WarpwaterError(f"{origin} {python!r} cannot import bpy: {last}")
    return exe, origin


def blender_side(python: str, command: str, n: int, outputs: str, frames: int, out: str | None = None,
                 timeout: float = 1800.0) -> dict:
    """Run :file:`blender_ocean.py` under ``python``; its JSON result plus ``wall_s``, the whole
    process's wall time (interpreter start included)."""
    cmd = [python, SCRIPT, command, "--n", str(n), "--size", str(SIZE), "--outputs", outputs, "--frames",
           str(frames), "--fps", str(FPS), "--wind", str(WIND), "--fetch-km", str(FETCH_KM), "--choppiness",
           str(CHOPPINESS)] + (["--out", out] if out else [])
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        tail = " | ".join(proc.stderr.strip().splitlines()[-3:])
        raise RuntimeError(f"blender_ocean.py {command} exited {proc.returncode}: {tail}")
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    res["wall_s"] = wall
    return res


def _ocean(n: int, device):
    from ..waves import SpectralOcean, Spectrum

    return SpectralOcean(Spectrum("jonswap", wind_speed=WIND, fetch=FETCH_KM * 1e3), resolution=n,
                         patch_sizes=(SIZE,), choppiness=CHOPPINESS, device=device)


def surface_kwargs(outputs) -> tuple[dict, str | None]:
    """``outputs=`` for ``WaterSurface`` where this tree accepts it, else ({}, a note)."""
    from ..surface import WaterSurface

    if "outputs" in inspect.signature(WaterSurface.__init__).parameters:
        return {"outputs": tuple(outputs)}, None
    return {}, "WaterSurface has no outputs= on this tree: the full update was timed"


def warpwater_frames(n: int, outputs, frames: int, device=None) -> dict:
    """Median per-frame wall time [ms] of ``WaterSurface.update`` on an N x N ocean (mesh of
    (N + 1)^2 vertices over the patch) after two warm-up frames."""
    import warp as wp

    from ..surface import WaterSurface

    device = resolve_device(device)
    kwargs, note = surface_kwargs(outputs)
    surf = WaterSurface(_ocean(n, device), size=(SIZE, SIZE), resolution=(n + 1, n + 1), device=device, **kwargs)
    t = 1.0
    for _ in range(2):
        t += 1.0 / FPS
        surf.update(t)
    wp.synchronize_device(device)
    samples = []
    for _ in range(frames):
        t += 1.0 / FPS
        start = time.perf_counter()
        surf.update(t)
        wp.synchronize_device(device)
        samples.append((time.perf_counter() - start) * 1e3)
    return {"ms": statistics.median(samples), "samples": samples, "vertices": surf.vertex_count, "note": note,
            "has_bvh": surf.has_bvh if hasattr(surf, "has_bvh") else surf.mesh is not None}  # no lazy build


def simulate_write_arg() -> tuple[list[str], str | None]:
    """``["--write", "points,normals"]`` where the CLI has ``--write``, else ([], a note)."""
    from ..cli.main import build_parser

    try:
        import contextlib
        import io

        with contextlib.redirect_stderr(io.StringIO()):
            build_parser().parse_args(["simulate", "in.usda", "--out", "out.usdc", "--write", "points,normals"])
    except SystemExit:
        return [], "simulate has no --write on this tree: points, normals and foam were written"
    return ["--write", "points,normals"], None


def write_job_scene(n: int, path: str, device=None) -> str:
    """The warpwater job's input stage, as a user authors one (and as ``usd_assets/`` ship them):
    an Xform water prim carrying the ocean's ``warpwater:`` attributes, the grid generated from
    ``size`` and ``resolution``; the fps, Y-up metres. Nothing simulated is stored in it: like
    Blender's side, the job starts from the scene's description."""
    from pxr import Sdf, Usd, UsdGeom

    from ..core import atomic_output
    from ..io.usd_conventions import usd_attribute_value
    from ..scene import WaterBody

    body = WaterBody(_ocean(n, device), size=(SIZE, SIZE), resolution=(n + 1, n + 1))
    with atomic_output(path, "path") as tmp:
        stage = Usd.Stage.CreateNew(tmp)
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
        UsdGeom.SetStageMetersPerUnit(stage, 1.0)
        stage.SetTimeCodesPerSecond(FPS)
        stage.SetFramesPerSecond(FPS)
        stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/World").GetPrim())
        prim = UsdGeom.Xform.Define(stage, "/World/Ocean").GetPrim()
        prim.CreateAttribute("warpwater:model", Sdf.ValueTypeNames.Token, custom=True).Set(body.model_name)
        for name, value in body.attributes().items():
            type_name, v = usd_attribute_value(name, value)
            prim.CreateAttribute(f"warpwater:{name}", type_name, custom=True).Set(v)
        stage.GetRootLayer().Save()
    return path


def warpwater_job(scene_path: str, out: str, frames: int, device=None, timeout: float = 1800.0) -> dict:
    """Wall time [s] of a fresh ``python -m warpwater simulate`` process writing ``frames`` frames."""
    write, note = simulate_write_arg()
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([root, *filter(None, [os.environ.get("PYTHONPATH")])]))
    cmd = [sys.executable, "-m", "warpwater", "simulate", scene_path, "--out", out, "--frames", str(frames), "--fps",
           str(FPS), "--quiet", "--force", *write] + (["--device", str(device)] if device is not None else [])
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        tail = " | ".join(proc.stderr.strip().splitlines()[-3:])
        raise RuntimeError(f"warpwater simulate exited {proc.returncode}: {tail}")
    return {"wall_s": wall, "note": note}


def _row(case: str, n: int, device, ms: float, blender_ms: float, bpy_version: str, **extra) -> dict:
    goal = GOALS.get((case, n))
    speedup = blender_ms / ms if ms > 0 else float("nan")
    return {"area": "peer", "case": case, "quality": n, "quality_name": "N", "size": (n + 1) ** 2,
            "device": str(device), "ms": ms, "baseline": f"Blender {bpy_version} Ocean modifier",
            "baseline_ms": blender_ms, "speedup": speedup, "goal": goal,
            "pass": None if goal is None or not np.isfinite(speedup) else bool(speedup >= goal),
            "error": float("nan"), "error_metric": ERROR_METRIC, "load_avg": _load(), **extra}


def _load() -> float | None:
    """The 1-minute load average when the row is made (other work on the cores skews the ratio)."""
    try:
        return round(os.getloadavg()[0], 2)
    except (AttributeError, OSError):
        return None


def _failed(case: str, n: int, device, exc: Exception, bpy_version: str = "?") -> dict:
    row = _row(case, n, device, float("nan"), float("nan"), bpy_version)
    row["failure"] = f"{type(exc).__name__}: {str(exc).splitlines()[0][:300] if str(exc) else ''}"
    return row


def run(device=None, repeats=10, quick=False, python=None, echo=True) -> list[dict]:
    """The peer rows (module docstring), or [] with a printed note when no interpreter has bpy."""
    exe, how = find_bpy_python(python)
    if exe is None:
        if echo:
            print(f"peer blender: skipped ({how})")
        return []
    device = resolve_device(device)
    small, big = (64, None) if quick else (256, 1024)
    frames = max(3, repeats)
    cases = [("frame_displacement", small, frames), ("frame_normals_foam", small, frames)]
    if big is not None:
        cases.append(("frame_normals_foam", big, max(3, repeats // 3)))
    rows, version = [], "?"
    for case, n, count in cases:  # Blender then warpwater per case: the two share the machine's state
        try:
            bl = blender_side(exe, "frames", n, BLENDER_OUTPUTS[case], count)
            version = bl["bpy"]
            ww = warpwater_frames(n, SURFACE_OUTPUTS[case], count, device)
            rows.append(_row(case, n, device, ww["ms"], statistics.median(bl["ms"]), version,
                             outputs=",".join(SURFACE_OUTPUTS[case]), note=ww["note"], has_bvh=ww["has_bvh"],
                             min_ms=min(ww["samples"]), blender_min_ms=min(bl["ms"]),
                             blender_first_ms=bl["first_ms"], blender_attributes=bl["attributes"],
                             vertices=ww["vertices"], blender_vertices=bl["vertices"], interpreter=how))
        except Exception as exc:  # report the failure in its row, go on with the others
            rows.append(_failed(case, n, device, exc, version))
    job_frames = 8 if quick else JOB_FRAMES
    runs = 1 if quick else 2
    try:
        with tempfile.TemporaryDirectory(prefix="ww_peer_") as tmp:
            scene = write_job_scene(small, os.path.join(tmp, "scene.usda"), device)
            bl_s, ww_s, bl_1, ww_1, note = [], [], [], [], None
            for _ in range(runs):  # alternate, best of the runs (the first may fill caches); a one-frame
                # job of each too: its wall time is the fixed cost (start, scene, save)
                bl = blender_side(exe, "job", small, "displacement", job_frames, out=os.path.join(tmp, "blender.usdc"))
                version = bl["bpy"]
                bl_s.append(bl["wall_s"])
                ww = warpwater_job(scene, os.path.join(tmp, "warpwater.usdc"), job_frames, device)
                ww_s.append(ww["wall_s"])
                note = ww["note"]
                bl_1.append(blender_side(exe, "job", small, "displacement", 1,
                                         out=os.path.join(tmp, "blender1.usdc"))["wall_s"])
                ww_1.append(warpwater_job(scene, os.path.join(tmp, "warpwater1.usdc"), 1, device)["wall_s"])
            per = lambda total, fixed: 1e3 * (total - fixed) / max(job_frames - 1, 1)  # noqa: E731
            rows.append(_row("usd_job", small, device, 1e3 * min(ww_s) / job_frames, 1e3 * min(bl_s) / job_frames,
                             version, frames=job_frames, outputs="points,normals", note=note,
                             wall_s=ww_s, blender_wall_s=bl_s, blender_export_s=bl["export_s"],
                             fixed_s=min(ww_1), blender_fixed_s=min(bl_1), per_frame_ms=per(min(ww_s), min(ww_1)),
                             blender_per_frame_ms=per(min(bl_s), min(bl_1)), interpreter=how))
    except Exception as exc:
        rows.append(_failed("usd_job", small, device, exc, version))
    return rows


def format_rows(rows) -> str:
    """The peer table: warpwater and Blender ms per frame, speedup, goal and pass, notes below."""
    head = f"{'case':20} {'N':>5} {'warpwater ms':>13} {'Blender ms':>11} {'speedup':>8} {'goal':>6} {'pass':>5}"
    lines = [head, "-" * len(head)]
    notes = []
    for r in rows:
        goal = f">={r['goal']:g}x" if r.get("goal") else "-"
        ok = "-" if r.get("pass") is None else ("yes" if r["pass"] else "NO")
        lines.append(f"{r['case']:20} {r['quality']:>5} {r['ms']:13.2f} {r['baseline_ms']:11.2f} "
                     f"{r['speedup']:8.2f} {goal:>6} {ok:>5}")
        for key in ("failure", "note"):
            if r.get(key):
                notes.append(f"{r['case']} N={r['quality']}: {key}: {r[key]}")
        if r.get("fixed_s") is not None:
            noisy = min(r["per_frame_ms"], r["blender_per_frame_ms"]) <= 0
            notes.append(f"{r['case']} N={r['quality']}: one-frame job (fixed cost) warpwater {r['fixed_s']:.2f} s, "
                         f"Blender {r['blender_fixed_s']:.2f} s; the other frames {r['per_frame_ms']:.1f} vs "
                         f"{r['blender_per_frame_ms']:.1f} ms each" + (" (within the timing noise)" if noisy else ""))
    if rows:
        loads = [r["load_avg"] for r in rows if r.get("load_avg") is not None]
        load = f"; load average {min(loads):g}-{max(loads):g} on {os.cpu_count()} cores" if loads else ""
        lines.append(f"baseline: {rows[0]['baseline']} (subprocess: {rows[0].get('interpreter', '?')}); "
                     f"speedup = Blender ms / warpwater ms{load}")
    return "\n".join(lines + notes)

"""Clean failures (issue 15): every bad input or fault ends in one short message and an exit code,
outputs are written completely or not at all, and nothing is left behind (temp files, folders).

CLI exit codes: 2 bad input / unwritable output, 130 Ctrl-C, 143 SIGTERM, 1 a failed plan or an
unforeseen error. The signal tests run the CLI in a subprocess.
"""

import errno
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import warpwater.core as core
from warpwater.cli.main import main, short_message
from warpwater.core import WarpwaterError, check_output_path, write_atomic

pxr = pytest.importorskip("pxr")

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ASSETS = os.path.join(REPO, "usd_assets")
POOL = os.path.join(ASSETS, "pool_static.usda")
LAKE = os.path.join(ASSETS, "lake_gerstner.usda")
HULL = os.path.join(ASSETS, "hull_sea.usda")
GiB = 1 << 30


def run(*argv):
    return main([str(a) for a in argv])


def stderr_lines(capsys):
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip() and "Warp CUDA warning" not in ln]
    return err, lines


def assert_short(err, lines, *needles):
    """One or two lines, no traceback, no C++ symbols, the needles named."""
    assert 1 <= len(lines) <= 2, err
    assert "Traceback" not in err and "pxrInternal" not in err and "::" not in err, err
    for n in needles:
        assert n in err, (n, err)


def listing(folder):
    return sorted(os.listdir(folder))


# --------------------------------------------------------------------------------------------
# 1. out-of-memory requests are refused before allocating


def test_huge_image_is_refused_before_allocating(tmp_path, capsys, monkeypatch):
    # 8 GiB free: a 32768^2 frame (108 B a pixel of buffers alone: 116 GB) must be refused by the
    # estimate, naming the CLI parameter, before any file or buffer exists
    monkeypatch.setattr(core, "_available_bytes", lambda device=None: 8 * GiB)
    out = tmp_path / "big.png"
    assert run("render", POOL, "--out", out, "--width", 32768, "--height", 32768) == 2
    err, lines = stderr_lines(capsys)
    assert_short(err, lines, "--width", "GB", "free")
    assert listing(tmp_path) == []


def test_demo_refuses_a_huge_image_before_simulating(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(core, "_available_bytes", lambda device=None: 8 * GiB)
    assert run("demo", "--out", tmp_path / "d", "--image-size", 32768, 32768, "--quiet") == 2
    err, lines = stderr_lines(capsys)
    assert_short(err, lines, "--image-size", "needs about")
    assert listing(tmp_path) == []


def test_scene_renderer_refuses_huge_frames(monkeypatch):
    from warpwater.render.scene_adapter import SceneRenderer
    from warpwater.scene import load_scene

    monkeypatch.setattr(core, "_available_bytes", lambda device=None: 8 * GiB)
    with pytest.raises(WarpwaterError, match="width/height: needs about"):
        SceneRenderer(load_scene(POOL), 32768, 32768, device="cpu")


def test_frame_estimate_is_what_the_renderer_allocates():
    """The estimate is the renderer's own arrays: buffers, wavefront queues and the fixed-point
    accumulator, byte for byte."""
    import warp as wp

    from warpwater.render.raytrace import Renderer
    from warpwater.render.frame_memory import frame_bytes

    w, h = 37, 23
    r = Renderer(w, h, device="cpu", schedule="wavefront")
    queues = r._wavefront_queues()

    def struct_bytes(s):
        return sum(getattr(s, n).capacity for n in dir(s) if isinstance(getattr(s, n, None), wp.array))

    buffers = sum(a.capacity for a in r.buffers.values())
    wavefront = struct_bytes(queues[0][0]) + struct_bytes(queues[0][1]) + struct_bytes(queues[1]) \
        + struct_bytes(queues[2]) + r._fixed_accumulator().capacity
    assert frame_bytes(w, h) == buffers
    assert frame_bytes(w, h, wavefront=True) == buffers + wavefront


def test_pass_estimate_bounds_what_the_passes_allocate():
    """Every array the heaviest pass combination allocates in a first frame (hybrid reflections,
    screen-space refraction, ray-traced caustics), per pixel: the growth between two image sizes
    (fixed-size maps cancel) must stay within PASS_BYTES_PER_PIXEL (a sum of allocations bounds
    the peak)."""
    import warp as wp

    from warpwater.render.cli import frame_passes
    from warpwater.render.frame_memory import PASS_BYTES_PER_PIXEL
    from warpwater.render.scene_adapter import SceneRenderer

    sizes, totals = [(48, 32), (96, 64)], []
    for w, h in sizes:
        r = SceneRenderer.from_usd(POOL, w, h, device="cpu")
        made = []
        zeros, empty = wp.zeros, wp.empty

        def rec(f):
            def g(*a, **k):
                x = f(*a, **k)
                made.append(x.capacity)
                return x
            return g

        wp.zeros, wp.empty = rec(zeros), rec(empty)
        try:
            r.passes = frame_passes(r, "hybrid", "screen", "raytrace")
            r.render(0.0)
        finally:
            wp.zeros, wp.empty = zeros, empty
        totals.append(sum(made))
    per_pixel = (totals[1] - totals[0]) / (sizes[1][0] * sizes[1][1] - sizes[0][0] * sizes[0][1])
    assert 0 < per_pixel <= PASS_BYTES_PER_PIXEL, per_pixel


# --------------------------------------------------------------------------------------------
# 2. disk full while writing: one short error, temp file removed, old output intact


def test_disk_full_writer_is_one_short_error(tmp_path):
    path = tmp_path / "out.bin"
    path.write_bytes(b"old")

    def writer(tmp):
        with open(tmp, "wb") as f:
            f.write(b"x" * 100_000)
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(WarpwaterError) as info:
        write_atomic(path, writer, "--out")
    msg = str(info.value)
    assert "--out" in msg and "out.bin" in msg and "No space left on device" in msg and "left unchanged" in msg
    assert len(msg) < 300 and "\n" not in msg
    assert path.read_bytes() == b"old" and listing(tmp_path) == ["out.bin"]


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES])
def test_failed_rename_is_one_short_error(tmp_path, monkeypatch, code):
    path = tmp_path / "new" / "out.bin"

    def replace(src, dst):
        raise OSError(code, os.strerror(code))

    monkeypatch.setattr(core.os, "replace", replace)
    with pytest.raises(WarpwaterError, match=rf"out\.bin.*{os.strerror(code)}.*not written"):
        write_atomic(path, lambda tmp: open(tmp, "wb").write(b"data"), "--out")
    assert listing(tmp_path) == []  # the temp file and the folder made for it are gone


def test_stage_on_a_full_disk_is_one_short_error(tmp_path, monkeypatch, capsys):
    """USD reports a full disk in its own (long) words: on a file system with no space left the
    CLI says so in one short line, and the old stage and the folder are as they were."""
    from pxr import Sdf

    out = tmp_path / "out.usda"
    out.write_text("#usda 1.0\n")
    real_export = Sdf.Layer.Export
    real_statvfs = os.statvfs

    def export(layer, filename, *args, **kwargs):
        with open(filename, "w") as f:
            f.write("#usda 1.0\n" + "x" * 50_000)  # a partial stage
        raise pxr.Tf.ErrorException("Error in 'pxrInternal_v0_25__pxrReserved__::SdfLayer::_WriteToFile' at line "
                                     "1 in file layer.cpp : 'Failed to write " + "x" * 228_000 + "'")

    class Full:
        def __init__(self, st):
            self.f_frsize, self.f_files = st.f_frsize, st.f_files
            self.f_bavail, self.f_favail = 0, st.f_favail

    monkeypatch.setattr(Sdf.Layer, "Export", export)
    monkeypatch.setattr(core.os, "statvfs", lambda p: Full(real_statvfs(p)))
    assert run("simulate", LAKE, "--out", out, "--frames", 2, "--quiet") == 2
    monkeypatch.setattr(Sdf.Layer, "Export", real_export)
    err, lines = stderr_lines(capsys)
    assert_short(err, lines, "out.usda", "no space left")
    assert len(err) < 1000
    assert out.read_text() == "#usda 1.0\n" and listing(tmp_path) == ["out.usda"]


def test_render_on_a_full_disk(tmp_path, monkeypatch, capsys):
    from warpwater.render import image as image_mod

    real_open = open

    def full_open(p, mode="r", *a, **k):
        f = real_open(p, mode, *a, **k)
        if "w" in mode:
            f.close()
            raise OSError(errno.ENOSPC, "No space left on device", p)
        return f

    monkeypatch.setattr(image_mod, "open", full_open, raising=False)
    out = tmp_path / "img" / "a.png"
    assert run("render", POOL, "--out", out, "--width", 16, "--height", 12, "--quiet") == 2
    err, lines = stderr_lines(capsys)
    assert_short(err, lines, "--out", "a.png", "No space left on device")
    assert listing(tmp_path) == []


# --------------------------------------------------------------------------------------------
# 3. unwritable or impossible folders; no folder left behind


@pytest.mark.parametrize("where", ["proc", "proc_deep", "under_a_file", "empty"])
def test_unwritable_out_is_a_clear_error(tmp_path, capsys, where):
    (tmp_path / "afile").write_text("x")
    out = {"proc": "/proc/warpwater.png", "proc_deep": "/proc/ww-no-such/deep/warpwater.png",
           "under_a_file": str(tmp_path / "afile" / "sub" / "x.png"), "empty": str(tmp_path / "sub") + "/"}[where]
    assert run("render", POOL, "--out", out, "--width", 8, "--height", 8) == 2
    err, lines = stderr_lines(capsys)
    assert_short(err, lines, "--out")
    assert listing(tmp_path) == ["afile"]
    assert not os.path.exists("/proc/ww-no-such")


def test_path_check_creates_nothing_and_a_failed_write_removes_its_folders(tmp_path):
    deep = tmp_path / "a" / "b" / "c" / "out.txt"
    assert check_output_path("--out", deep) == str(deep)
    assert listing(tmp_path) == []  # the check itself makes no folder

    def broken(tmp):
        open(tmp, "w").write("partial")
        raise RuntimeError("writer bug")

    with pytest.raises(RuntimeError, match="writer bug"):  # not a disk problem: it propagates as it is
        write_atomic(deep, broken)
    assert listing(tmp_path) == []
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "keep.txt").write_text("k")
    with pytest.raises(RuntimeError):
        write_atomic(deep, broken)
    assert listing(tmp_path) == ["a"] and listing(tmp_path / "a") == ["keep.txt"]  # only what it made is gone
    write_atomic(deep, lambda tmp: open(tmp, "w").write("done"))
    assert deep.read_text() == "done" and listing(deep.parent) == ["out.txt"]


# --------------------------------------------------------------------------------------------
# 4. long file names: the temp name stays within NAME_MAX


def test_longest_file_names_write(tmp_path, capsys):
    limit = os.pathconf(tmp_path, "PC_NAME_MAX")
    png = "p" * (limit - 10) + ".png"  # a valid 245-character name on a 255-byte file system
    assert run("render", POOL, "--out", tmp_path / png, "--width", 8, "--height", 6, "--quiet") == 0
    stage = "s" * (limit - 5) + ".usda"  # 255 bytes exactly
    assert run("simulate", LAKE, "--out", tmp_path / stage, "--frames", 2, "--resolution", 9, "--quiet") == 0
    assert listing(tmp_path) == sorted([png, stage])
    too_long = "t" * limit + ".png"
    assert run("render", POOL, "--out", tmp_path / too_long, "--width", 8, "--height", 6) == 2
    err, lines = stderr_lines(capsys)
    assert_short(err, lines, "--out", f"{limit + 4} bytes")
    assert listing(tmp_path) == sorted([png, stage])


# --------------------------------------------------------------------------------------------
# 5. Ctrl-C and SIGTERM during a save (subprocess, real signals)

SLOW_SAVE = r"""
import sys, time
from pxr import Sdf

real_export = Sdf.Layer.Export

def slow_export(layer, filename, *args, **kwargs):
    # the real export into the temporary file, then a pause standing for a long write: the
    # signal arrives while the stage is being saved, before the rename
    ok = real_export(layer, filename, *args, **kwargs)
    with open(filename, "a") as f:
        f.write("#" + "x" * (12 << 20) + "\n")  # a 12 MB stage in the making
    print("SAVING", flush=True)
    time.sleep(60)
    return ok

Sdf.Layer.Export = slow_export
from warpwater.cli.main import main
sys.exit(main(sys.argv[1:]))
"""


def ctrl_c_as_in_a_terminal():
    """The child's SIGINT as a terminal user's command has it (default). A command started in the
    background of a non-interactive shell (``cmd &``, as a CI runner may start pytest) inherits
    SIGINT ignored, and POSIX keeps it so: Ctrl-C cannot reach such a process, nor this test's."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.parametrize("sig,code,word", [(signal.SIGTERM, 143, "terminated"), (signal.SIGINT, 130, "interrupted")])
def test_signal_during_a_save_leaves_the_old_output(tmp_path, sig, code, word):
    out = tmp_path / "out.usda"
    out.write_text("#usda 1.0\n(\n    doc = \"the earlier output\"\n)\n")
    before = out.read_bytes()
    env = dict(os.environ, PYTHONPATH=REPO)
    proc = subprocess.Popen([sys.executable, "-c", SLOW_SAVE, "simulate", LAKE, "--out", str(out), "--frames", "3",
                             "--resolution", "17", "--quiet"], cwd=REPO, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=ctrl_c_as_in_a_terminal)
    try:
        line = proc.stdout.readline()
        assert line.strip() == "SAVING", (line, proc.stderr.read() if proc.poll() is not None else "")
        assert any(n.startswith(".ww-") for n in os.listdir(tmp_path))  # the temp file is there mid-save
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == code, err
    lines = [ln for ln in err.splitlines() if ln.strip() and "Warp CUDA warning" not in ln]
    assert lines == [f"warpwater simulate: {word}"], err
    assert listing(tmp_path) == ["out.usda"] and out.read_bytes() == before


def test_sigterm_during_a_real_usd_save(tmp_path):
    """No patch: SIGTERM as soon as the save's temporary file appears (USD then also has its own
    temporary file beside it). Afterwards only the output is there, and it is the old stage or
    the complete new one."""
    out = tmp_path / "out.usda"
    old = "#usda 1.0\n(\n    doc = \"the earlier output\"\n)\n"
    out.write_text(old)
    env = dict(os.environ, PYTHONPATH=REPO)
    proc = subprocess.Popen([sys.executable, "-m", "warpwater", "simulate", LAKE, "--out", str(out), "--frames", "24",
                             "--resolution", "129", "--quiet"], cwd=REPO, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    seen = False
    try:
        deadline = time.monotonic() + 300
        while proc.poll() is None and time.monotonic() < deadline:
            if any(n.startswith(".ww-") for n in os.listdir(tmp_path)):
                seen = True
                proc.send_signal(signal.SIGTERM)
                break
            time.sleep(0.002)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert seen, "the save's temporary file never appeared"
    assert proc.returncode in (0, 143), err
    assert listing(tmp_path) == ["out.usda"]
    text = out.read_text()
    if text != old:  # the signal came after the rename: the new stage must be complete
        assert pxr.Usd.Stage.Open(str(out)).GetPrimAtPath("/World").IsValid()
    if proc.returncode == 143:
        assert [ln for ln in err.splitlines() if ln.strip() and "Warp CUDA" not in ln] == ["warpwater simulate: terminated"]


def test_ctrl_c_before_any_output(tmp_path):
    """Ctrl-C while the command is still starting (Warp import, kernel build): one line, 130."""
    env = dict(os.environ, PYTHONPATH=REPO)
    code = ("import os, signal, sys, warpwater.cli.main as m\n"
            "def cmd(args):\n    os.kill(os.getpid(), signal.SIGINT)\n    import time; time.sleep(30)\n"
            "m.COMMANDS['bench'] = cmd\nsys.exit(m.main(['bench', 'waves']))\n")
    res = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True, timeout=120,
                         preexec_fn=ctrl_c_as_in_a_terminal)
    assert res.returncode == 130, res.stderr
    assert [ln for ln in res.stderr.splitlines() if "Warp CUDA" not in ln and ln.strip()] == ["warpwater bench: interrupted"]


# --------------------------------------------------------------------------------------------
# 6. exit codes and short messages at the CLI boundary


def test_bad_input_exit_code_in_a_subprocess(tmp_path):
    env = dict(os.environ, PYTHONPATH=REPO)
    res = subprocess.run([sys.executable, "-m", "warpwater", "render", str(tmp_path / "none.usda"), "--out",
                          str(tmp_path / "o.png")], cwd=REPO, env=env, capture_output=True, text=True, timeout=120)
    lines = [ln for ln in res.stderr.splitlines() if ln.strip() and "Warp CUDA" not in ln]
    assert res.returncode == 2 and len(lines) == 1 and "none.usda" in lines[0] and "Traceback" not in res.stderr
    assert listing(tmp_path) == []


def test_usd_errors_are_short(tmp_path, capsys):
    bad = tmp_path / "bad.usda"
    bad.write_text("#usda 1.0\ndef Xform \"World\" {\n  custom double x = (\n")
    code = run("simulate", bad, "--out", tmp_path / "o.usda", "--quiet")
    assert code in (1, 2)
    err, lines = stderr_lines(capsys)
    assert_short(err, lines, "bad.usda")
    assert listing(tmp_path) == ["bad.usda"]


def test_runtime_errors_become_one_line(capsys, monkeypatch):
    import warpwater.cli.main as cli

    def boom(args):
        raise RuntimeError("Error in 'pxrInternal_v0_25_8__pxrReserved__::UsdStage::Open' at line 12 in file "
                           "stage.cpp : 'could not open layer'\n" + "more\n" * 5000)

    monkeypatch.setitem(cli.COMMANDS, "bench", boom)
    assert run("bench", "waves") == 1
    err, lines = stderr_lines(capsys)
    assert_short(err, lines, "could not open layer")
    assert len(err) < 1000
    monkeypatch.setitem(cli.COMMANDS, "bench", lambda args: (_ for _ in ()).throw(MemoryError()))
    assert run("bench", "waves") == 2
    assert "out of memory" in capsys.readouterr().err


def test_short_message():
    text = "Error in 'pxrInternal_v0_25__pxrReserved__::SdfLayer::Save' at line 9 in file a.cpp : 'bad'"
    assert short_message(text) == "'bad'"
    long = short_message("a\nb\nc\n" + "x" * 5000)
    assert long.count("\n") == 1 and long.endswith("...")
    assert len(short_message("y" * 5000)) <= 400


def test_plan_exit_codes(tmp_path, capsys):
    assert run("plan", HULL, "--budget-ms", 1e6) == 0
    assert run("plan", HULL, "--budget-ms", 1e-6) == 1  # no configuration is that cheap
    err = capsys.readouterr().err
    assert "budget of 1e-06 ms is not met" in err
    table = tmp_path / "table.json"
    table.write_text(json.dumps([{"version": 1}]))
    assert run("plan", HULL, "--table", table) == 2
    err, lines = stderr_lines(capsys)
    assert_short(err, lines, "--table", "JSON object", "a list")
    table.write_text("{not json")
    assert run("plan", HULL, "--table", table) == 2
    assert "cannot be read as JSON" in capsys.readouterr().err


def test_plan_table_list_from_python(tmp_path):
    from warpwater.plan import SceneNeeds, plan

    table = tmp_path / "t.json"
    table.write_text("[]")
    with pytest.raises(WarpwaterError, match="must hold a JSON object"):
        plan(SceneNeeds(), str(table))
    with pytest.raises(WarpwaterError, match="table must be a planner table"):
        plan(SceneNeeds(), [1, 2])


# --------------------------------------------------------------------------------------------
# 7. numbers in messages are plain


def test_messages_print_plain_numbers(rng):
    from warpwater.core import check_finite, check_int, check_positive, check_range

    v = -float(rng.integers(1, 1000))
    with pytest.raises(WarpwaterError) as info:
        check_positive("x", v)
    assert str(info.value) == f"x must be > 0, got {int(v)}"
    arr = np.array([v, 2.0])
    with pytest.raises(WarpwaterError) as info:
        check_positive("x", arr)
    assert str(info.value) == f"x must be > 0, got [{int(v)}] in [{int(v)}, 2]"
    f = float(rng.uniform(1.5, 9.5))
    with pytest.raises(WarpwaterError) as info:
        check_range("y", f, 0.0, 1.0)
    shown = str(info.value).split("got ")[1]
    assert abs(float(shown) - f) <= 5e-6 * f  # 6 significant digits
    for bad in (np.float64(2.5), float("nan")):
        with pytest.raises(WarpwaterError) as info:
            check_int("n", bad)
        assert "np." not in str(info.value) and "array" not in str(info.value)
    with pytest.raises(WarpwaterError) as info:
        check_finite("p", [1.0, float("nan"), 3.0])
    assert str(info.value).endswith("got [nan] in [1, nan, 3]")
    for e in ("array(", "[-5.]", "np.float"):
        assert e not in str(info.value)


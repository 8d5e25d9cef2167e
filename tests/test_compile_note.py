"""warpwater.compile_note: one line on stderr before Warp compiles the first kernel module of a
process (cold kernel cache), however many modules follow; nothing when all are cached."""

import os
import subprocess
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
NOTE = "warpwater: compiling Warp kernels for the CPU"
CODE = """
import sys
import warp as wp
import warpwater as ww
from warpwater import compile_note

@wp.kernel
def own_kernel(a: wp.array(dtype=float)):  # a script's own kernel: compiled without the note
    a[wp.tid()] = 1.0

wp.launch(own_kernel, dim=1, inputs=[wp.zeros(1, dtype=float, device="cpu")], device="cpu")
print("own kernel done", file=sys.stderr, flush=True)
# two wave models: two warpwater kernel modules to compile on a cold cache
ww.SineWaves.fbm(octaves=2, wavelength=2.5, amplitude=0.01).evaluate([[0.0, 0.0]], 0.5, device="cpu").numpy()
ww.GerstnerWaves.from_wind(wind_speed=5.0, count=3).evaluate([[1.0, 0.0]], 0.5, device="cpu").numpy()
print("printed", compile_note.printed())
"""


def run(cache, **env_vars):
    env = dict(os.environ, WARP_CACHE_PATH=str(cache), PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.pop("WARPWATER_COMPILE_NOTE", None)
    env.update(env_vars)
    script = cache.parent / "script.py"  # a file: Warp reads a kernel's source from it
    script.write_text(CODE)
    done = subprocess.run([sys.executable, str(script)], env=env, capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    return done


def test_note_once_on_a_cold_cache_and_never_on_a_warm_one(tmp_path):
    """The Python API says it too (importing warpwater turns the note on), after the script's own
    kernel (not warpwater's: no note) and once for warpwater's two modules."""
    cold = run(tmp_path / "kernels")
    assert cold.stderr.count(NOTE) == 1, cold.stderr
    assert cold.stderr.index("own kernel done") < cold.stderr.index(NOTE), cold.stderr
    assert "printed True" in cold.stdout
    line = next(ln for ln in cold.stderr.splitlines() if NOTE in ln)
    assert str(tmp_path / "kernels") in line and "first run only" in line
    warm = run(tmp_path / "kernels")
    assert NOTE not in warm.stderr and "printed False" in warm.stdout, warm.stderr


def test_note_off_by_environment(tmp_path):
    quiet = run(tmp_path / "kernels", WARPWATER_COMPILE_NOTE="0")
    assert NOTE not in quiet.stderr and "printed False" in quiet.stdout, quiet.stderr


def test_disable_restores_warp():
    from warp._src import context

    from warpwater import compile_note

    compile_note.disable()  # the CLI, run in this process by other tests, may have enabled it
    before = context.Module._run_codegen
    assert compile_note.enable()
    assert context.Module._run_codegen is not before
    compile_note.disable()
    assert context.Module._run_codegen is before


def test_every_cli_command_enables_the_note(monkeypatch, tmp_path):
    """The CLI turns the note on before its command runs (what the README promises)."""
    from warpwater import compile_note
    from warpwater.cli import main as cli

    calls = []
    monkeypatch.setattr(compile_note, "enable", lambda *a, **k: calls.append("enable") or True)
    monkeypatch.setitem(cli.COMMANDS, "plan", lambda args: calls.append("plan") or 0)
    assert cli.main(["plan", os.path.join(ROOT, "usd_assets", "pond_sines.usda")]) == 0
    assert calls == ["enable", "plan"]


def test_quiet_cli_commands_print_no_note(monkeypatch):
    """--quiet keeps stderr to errors: the CLI turns the note off instead (a signal test reads the
    whole of stderr of a cold first run)."""
    from warpwater import compile_note
    from warpwater.cli import main as cli

    calls = []
    monkeypatch.setattr(compile_note, "enable", lambda *a, **k: calls.append("enable") or True)
    monkeypatch.setattr(compile_note, "disable", lambda *a, **k: calls.append("disable"))
    monkeypatch.setitem(cli.COMMANDS, "simulate", lambda args: calls.append("simulate") or 0)
    scene = os.path.join(ROOT, "usd_assets", "pond_sines.usda")
    assert cli.main(["simulate", scene, "--out", "unused.usda", "--quiet"]) == 0
    assert calls == ["disable", "simulate"]

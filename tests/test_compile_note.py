"""warpwater.compile_note: one line on stderr before Warp compiles the first kernel module of a
process (cold kernel cache), however many modules follow; nothing when all are cached."""

import os
import subprocess
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
NOTE = "warpwater: compiling Warp kernels for the CPU"
CODE = """
import warpwater as ww
from warpwater import compile_note
assert compile_note.enable()
# two wave models: two kernel modules to compile on a cold cache
ww.SineWaves.fbm(octaves=2, wavelength=2.5, amplitude=0.01).evaluate([[0.0, 0.0]], 0.5, device="cpu").numpy()
ww.GerstnerWaves.from_wind(wind_speed=5.0, count=3).evaluate([[1.0, 0.0]], 0.5, device="cpu").numpy()
print("printed", compile_note.printed())
"""


def run(cache):
    env = dict(os.environ, WARP_CACHE_PATH=str(cache), PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-c", CODE], env=env, capture_output=True, text=True, timeout=600,
                          check=True, cwd=ROOT)


def test_note_once_on_a_cold_cache_and_never_on_a_warm_one(tmp_path):
    cold = run(tmp_path / "kernels")
    assert cold.stderr.count(NOTE) == 1, cold.stderr
    assert "printed True" in cold.stdout
    line = next(ln for ln in cold.stderr.splitlines() if NOTE in ln)
    assert str(tmp_path / "kernels") in line and "a minute" in line
    warm = run(tmp_path / "kernels")
    assert NOTE not in warm.stderr and "printed False" in warm.stdout, warm.stderr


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

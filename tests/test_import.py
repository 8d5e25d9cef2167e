"""`import warpwater` needs only warp and numpy; the public names resolve."""

import subprocess
import sys


def test_import_loads_no_io_libraries():
    code = ("import sys, warpwater; "
            "bad = [m for m in ('pxr', 'trimesh', 'torch', 'tqdm', 'scipy', 'matplotlib') if m in sys.modules]; "
            "print(','.join(bad))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"import warpwater loaded {out.stdout.strip()}"


def test_public_names_resolve():
    import warpwater

    for name in warpwater.__all__:
        assert getattr(warpwater, name) is not None, name


def test_python_m_help():
    out = subprocess.run([sys.executable, "-m", "warpwater", "--help"], capture_output=True, text=True)
    assert out.returncode == 0
    for cmd in ("demo", "simulate", "render", "plan", "bench"):
        assert cmd in out.stdout


HELP_TIMED = r"""
import contextlib, io, sys, time
t0 = time.perf_counter()
from warpwater.cli.main import main
for argv in (["--help"], ["demo", "--help"], ["simulate", "--help"], ["render", "--help"], ["plan", "--help"],
             ["bench", "--help"], ["--version"]):
    with contextlib.redirect_stdout(io.StringIO()) as out:
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
    assert code in (0, None) and out.getvalue(), argv
print(time.perf_counter() - t0, ",".join(m for m in ("warp", "numpy", "pxr") if m in sys.modules))
"""


def test_every_help_is_instant_and_imports_no_warp():
    """`warpwater --help` and every subcommand's --help parse without Warp (or numpy, USD): the
    parsers live in warpwater.cli.parsers and `import warpwater` is lazy."""
    out = subprocess.run([sys.executable, "-c", HELP_TIMED], capture_output=True, text=True, check=True)
    seconds, loaded = out.stdout.split()[0], out.stdout.split()[1:]
    assert loaded == [], f"--help imported {loaded}"
    assert float(seconds) < 1.0  # argparse only: ~0.05 s here, Warp's import alone takes ~1 s


def test_import_is_lazy_and_complete():
    """`import warpwater` loads no Warp; the first public name loads every name as an eager import
    did, the "flow" wave model registered."""
    code = ("import sys, warpwater; before = 'warp' in sys.modules; m = warpwater.SineWaves; "
            "print(before, 'warp' in sys.modules, warpwater.model_class('flow').__name__, "
            "all(n in dir(warpwater) for n in warpwater.__all__))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "True", "FlowWater", "True"]


def test_unknown_attribute_is_an_attribute_error():
    import pytest

    import warpwater

    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        warpwater.nope  # noqa: B018
    code = "import warpwater as ww; print(ww.io.StageWriter.__name__, ww.core.resolve_device.__name__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["StageWriter", "resolve_device"]  # subpackages as attributes, as before


def test_flow_model_is_registered_however_the_package_is_entered():
    """The lazy package still registers the "flow" wave model when the first import is a
    submodule (the eager package import did it before)."""
    for first in ("from warpwater.waves.base import model_class",
                  "from warpwater.io import build_water_model; from warpwater.waves import model_class",
                  "from warpwater.flow import FlowWater; from warpwater.waves import model_class"):
        code = f"{first}; print(model_class('flow').__name__)"
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
        assert out.stdout.split()[-1] == "FlowWater", first

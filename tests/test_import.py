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
    for cmd in ("demo", "simulate", "bench"):
        assert cmd in out.stdout

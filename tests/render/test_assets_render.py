"""Every example scene in usd_assets/ renders with `warpwater render` after the plain
``pip install .`` (only base dependencies: usd-core, OpenEXR and Pillow for the outputs): a
linear .exr read back with OpenEXR is finite, non-negative and not one constant colour; the .png
of the same frame, read back with Pillow, is not constant either."""

import os

import numpy as np
import pytest

REPO = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")
ASSETS = sorted(f for f in os.listdir(os.path.join(REPO, "usd_assets")) if f.endswith(".usda"))


def test_assets_are_found():
    assert len(ASSETS) >= 8, ASSETS


@pytest.mark.parametrize("name", ASSETS)
def test_asset_renders(name, tmp_path):
    import OpenEXR
    from PIL import Image

    from warpwater.cli.main import main

    scene = os.path.join(REPO, "usd_assets", name)
    for out in ("frame.exr", "frame.png"):
        rc = main(["render", scene, "--out", str(tmp_path / out), "--width", "48", "--height", "27",
                   "--time", "0.5", "--device", "cpu", "--quiet"])
        assert rc == 0
    with OpenEXR.File(str(tmp_path / "frame.exr")) as f:
        rgb = np.asarray(f.channels()["RGB"].pixels, dtype=np.float64)
    assert rgb.shape == (27, 48, 3)
    assert np.isfinite(rgb).all() and rgb.min() >= 0.0
    # not one constant colour: the spread across pixels is well above float32 round-off
    assert rgb.reshape(-1, 3).std(axis=0).max() > 1e-3 * max(rgb.max(), 1e-6), rgb.reshape(-1, 3).std(axis=0)
    png = np.asarray(Image.open(tmp_path / "frame.png").convert("RGB"))
    assert png.shape == (27, 48, 3) and len(np.unique(png.reshape(-1, 3), axis=0)) > 1

import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.fixture(scope="session")
def small_stage(tmp_path_factory):
    """A simulated 32 x 32 lake with five floating bodies, 8 frames at 24 fps."""
    import warpwater as ww

    scene = ww.scene.with_overrides(ww.load_scene(os.path.join(ROOT, "usd_assets", "crates_lake.usda")), resolution=32)
    out = tmp_path_factory.mktemp("view") / "crates.usda"
    return ww.simulate(scene, out, frames=8, progress=False)

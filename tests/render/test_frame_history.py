"""Frames rendered out of order equal the serial loop's, bit for bit, also over the spectral
ocean whose foam carries state from frame to frame (render/frame_history.py): the FFT ocean's
foam after a replay of its last h updates equals the foam of the whole serial history, and a
renderer that renders frames in any order (as a Ray worker or a --resume does) gives the serial
frames. A dynamic-wave layer (never forgets) is refused out of order."""

import numpy as np
import pytest

from warpwater.render.cli import frame_clock
from warpwater.render.frame_history import FrameClock, history_frames
from warpwater.render.scene_adapter import SceneRenderer
from warpwater.waves.ocean import SpectralOcean
from warpwater.waves.spectrum import Spectrum

ASSET = "usd_assets/ocean_spectral.usda"


def _ocean(decay):
    return SpectralOcean(Spectrum("jonswap", wind_speed=14.0, fetch=1e5), resolution=64, patch_sizes=(40.0,),
                         choppiness=1.4, foam_decay=decay, foam_threshold=0.6, seed=3, device="cpu")


@pytest.mark.parametrize("decay", [0.05, 0.2])
def test_ocean_foam_forgets_after_history_steps(decay):
    fps = 24.0
    serial = _ocean(decay)
    h = serial.history_steps(1.0 / fps)
    assert h == int(np.ceil(1.05 * decay * np.log(1024.0) * fps)) + 1
    k = h + 7
    for j in range(k + 1):
        serial.update(j / fps)
        if j == k - h - 1:
            mid = serial._maps.foam.numpy().copy()
    ref = serial._maps.foam.numpy()
    assert ref.max() > 0.1 and np.count_nonzero(ref) > 50  # foam there, decaying over the frames
    # a second ocean with another past (a late frame, then nothing for a while) replays k-h .. k
    other = _ocean(decay)
    other.update(3.3)
    for j in range(k - h, k + 1):
        other.update(j / fps)
    np.testing.assert_array_equal(other._maps.foam.numpy(), ref)
    # without the history the foam differs (the replay is needed: this test can fail)
    short = _ocean(decay)
    for j in range(k - 2, k + 1):
        short.update(j / fps)
    assert not np.array_equal(short._maps.foam.numpy(), ref)
    assert mid.max() > 0.0

def test_frames_in_any_order_equal_the_serial_frames():
    o = {"time": 0.25, "fps": 24.0}
    serial = SceneRenderer.from_usd(ASSET, 24, 16, "cpu", supersample=1)
    h = history_frames(serial, o["fps"])
    assert h is not None and h > 0  # the asset's ocean writes foam
    clock = FrameClock(serial, o["time"], o["fps"])
    want = {}
    for k in range(6):
        clock.prepare(k)
        want[k] = serial.render(clock.time(k), buffers=False)[0].numpy().copy()
        clock.done(k)
    assert clock.replayed == 0  # in order: nothing replayed
    worker = SceneRenderer.from_usd(ASSET, 24, 16, "cpu", supersample=1)
    wclock = frame_clock(worker, o, resumed=True)
    for k in (5, 2, 3, 0, 4):  # a Ray worker's or a resumed job's order
        wclock.prepare(k)
        got = worker.render(wclock.time(k), buffers=False)[0].numpy()
        wclock.done(k)
        np.testing.assert_array_equal(got, want[k], err_msg=f"frame {k}")
    assert wclock.replayed > 0


def test_a_layer_that_never_forgets_is_refused_out_of_order():
    from warpwater.core import WarpwaterError
    from warpwater.waves.dynamic.layer import DynamicWaves

    assert DynamicWaves.history_steps(object.__new__(DynamicWaves), 1 / 24) is None

    class _R:  # a renderer whose one water surface is a dynamic layer
        class water:
            surfaces = [type("S", (), {"model": object.__new__(DynamicWaves)})()]

    with pytest.raises(WarpwaterError, match=r"--workers: the scene's water carries state .* simulate the scene first"):
        frame_clock(_R(), {"time": 0.0, "fps": 24.0}, resumed=True, flag="--workers")


def test_played_back_water_has_no_history(tmp_path):
    """A simulated stage's water is played back from its time samples: a function of t, whatever
    its wave model (here the dynamic layer of boat_bay), so out-of-order frames are allowed."""
    from warpwater.scene import load_scene, simulate, with_overrides

    out = tmp_path / "bay.usda"
    simulate(with_overrides(load_scene("usd_assets/boat_bay.usda"), resolution=24), out, frames=3, progress=False)
    r = SceneRenderer.from_usd(str(out), 16, 12, "cpu", supersample=1)
    assert history_frames(r, 24.0) == 0
    live = SceneRenderer.from_usd("usd_assets/boat_bay.usda", 16, 12, "cpu", supersample=1)
    assert history_frames(live, 24.0) is None

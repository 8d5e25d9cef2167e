"""``warpwater bench view``: what the browser viewer (``warpwater view``) costs.

Rows (``area`` "view"):

- ``server_NNN``: the server's cost per frame of playback of an N^2 water mesh (the built-in
  sea, simulated into a .usdc stage): ``read_ms`` (one frame's points, normals and foam read
  from the stage) + ``send_ms`` (world transform and foam colours in the Warp kernel, GLB
  packing, queueing to viser) = ``ms``; ``mb_per_frame`` what goes over the websocket.
  ``baseline_ms`` = ``read_ms`` (the stage read alone).
- ``browser_NNN``: water frames per second a page in headless Chromium (WebGL on SwiftShader,
  software: a GPU browser draws faster) takes while the stage plays (``fps``: the server sends a
  frame when the page has handled the last, ``ViewServer.sync``), beside the frames per second
  the same page draws paused (``baseline_fps``, requestAnimationFrame); ``ms`` = 1000 / fps,
  ``baseline_ms`` = 1000 / baseline_fps; ``raf_fps`` the page's draw rate while playing. ``rss_mb`` the server process's own resident memory (``RssAnon``: without the .usdc
  pages USD maps) after the playback and ``rss_growth_mb`` its growth over the timed playback.
  Skipped (a note) without a chromium executable.
- ``live_NNN``: live mode on ``device``: one simulated frame of ``usd_assets/crates_lake.usda``
  (Gerstner waves, five floating bodies) at N^2 (``sim_ms``), and its transfer (shading, GLB,
  queueing: ``send_ms``); ``ms`` = sim + send, ``baseline_ms`` = sim alone.

``error`` is 0 (no reference: these rows time a pipeline whose parts the tests check).
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _rss_mb(field: str = "RssAnon") -> float:
    """This process's resident memory [MB]: ``RssAnon`` (its own, not the stage file's pages USD
    maps from a .usdc, which the kernel can drop) or ``VmRSS`` (all of it)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(field + ":"):
                    return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _row(case, size, device, ms, baseline, baseline_ms, **extra):
    return dict(area="view", case=case, quality="-", size=size, device=str(device), ms=float(ms), baseline=baseline,
                baseline_ms=float(baseline_ms), speedup=float(baseline_ms) / float(ms) if ms > 0 else float("nan"),
                error=0.0, error_metric="none (timing rows)", **extra)


def _stage(folder, res, frames, device):
    import warpwater as ww

    return ww.simulate(ww.default_scene(resolution=res), os.path.join(folder, f"sea{res}.usdc"), frames=frames,
                       progress=False, device=device)


def _server_rows(path, res, frames):
    from ..view.server import ViewServer
    from ..view.stage_stream import StageStream

    src = StageStream(path)
    view = ViewServer(src, port=0)
    try:
        reads, sends = [], []
        for k in range(frames):
            t0 = time.perf_counter()
            fr = src.frame(src.start + k * src.frame_step)
            t1 = time.perf_counter()
            view.show(fr)
            reads.append(t1 - t0)
            sends.append(time.perf_counter() - t1)
        mb = view.bytes_sent / max(view.frames_sent, 1) / 1e6
    finally:
        view.stop()
    read, send = 1e3 * statistics.median(reads[1:]), 1e3 * statistics.median(sends[1:])
    return [_row(f"server_{res}", f"{res}^2", "cpu", read + send, "stage read alone", read, read_ms=read,
                 send_ms=send, mb_per_frame=mb)]


RAF_JS = ("new Promise(r => { let n = 0; const t0 = performance.now();"
          " function f() { n++; const dt = performance.now() - t0;"
          " if (dt < %d) requestAnimationFrame(f); else r(1000 * n / dt); } requestAnimationFrame(f); })")


def _browser_rows(path, res, seconds):
    from ..view.browser import BrowserError, HeadlessChromium, find_chromium
    from ..view.server import Player, ViewServer
    from ..view.stage_stream import StageStream

    if find_chromium() is None:
        print("bench view: note: no chromium executable; browser rows skipped", file=sys.stderr)
        return []
    src = StageStream(path)
    view = ViewServer(src, port=0)
    player = Player(view, playing=False)
    view.start(player.loop)
    try:
        with HeadlessChromium(960, 540) as b:
            b.navigate(f"http://127.0.0.1:{view.port}/")
            deadline = time.monotonic() + 60
            while not view.server.get_clients() and time.monotonic() < deadline:
                time.sleep(0.2)
            time.sleep(3.0)  # the first mesh reaches the page
            paused = b.evaluate(RAF_JS % int(1000 * seconds), timeout=120.0)
            player.play.value = True
            time.sleep(1.0)
            rss0, sent0, t0 = _rss_mb(), view.frames_sent, time.perf_counter()
            playing = b.evaluate(RAF_JS % int(1000 * seconds), timeout=120.0)
            sent = (view.frames_sent - sent0) / (time.perf_counter() - t0)
            rss1 = _rss_mb()
    except (BrowserError, TimeoutError) as exc:
        print(f"bench view: note: headless chromium failed ({exc}); browser rows skipped", file=sys.stderr)
        return []
    finally:
        view.stop()
    return [_row(f"browser_{res}", f"{res}^2", "chromium", 1e3 / max(sent, 1e-9), "same page paused", 1e3 / paused,
                 fps=sent, baseline_fps=paused, raf_fps=playing, rss_mb=rss1, rss_growth_mb=rss1 - rss0)]


def _live_rows(res, frames, device):
    from ..view.live import LiveSource
    from ..view.server import ViewServer

    src = LiveSource.from_usd(os.path.join(ROOT, "usd_assets", "crates_lake.usda"), resolution=res, device=device)
    view = ViewServer(src, port=0, device=src.device)
    try:
        sims, sends = [], []
        for _ in range(frames):
            t0 = time.perf_counter()
            src.step()
            t1 = time.perf_counter()
            view.show(src.frame())
            sims.append(t1 - t0)
            sends.append(time.perf_counter() - t1)
    finally:
        view.stop()
    sim, send = 1e3 * statistics.median(sims[2:]), 1e3 * statistics.median(sends[2:])
    return [_row(f"live_{res}", f"{res}^2", src.device, sim + send, "simulation alone", sim, sim_ms=sim,
                 send_ms=send)]


def run(device=None, repeats=10, quick=False) -> list[dict]:
    from ..core import resolve_device

    device = resolve_device(device)
    sizes = (32, 64) if quick else (256, 512)
    frames = max(int(repeats), 4)
    rows = []
    with tempfile.TemporaryDirectory(prefix="warpwater-bench-view-") as tmp:
        for res in sizes:
            path = _stage(tmp, res, frames + 1, device)
            rows += _server_rows(path, res, frames)
            rows += _browser_rows(path, res, 2.0 if quick else 5.0)
            os.remove(path)
    for res in ((32,) if quick else (128, 256)):
        rows += _live_rows(res, frames + 2, device)
    return rows


def format_rows(rows) -> str:
    """The view rows' own numbers, one line each."""
    out = []
    for r in rows:
        extra = ", ".join(f"{k} {r[k]:.3g}" for k in ("read_ms", "send_ms", "sim_ms", "mb_per_frame", "fps",
                                                      "baseline_fps", "raf_fps", "rss_mb", "rss_growth_mb")
                          if k in r)
        out.append(f"{r['case']:12} {r['device']:9} {r['ms']:9.2f} ms  ({extra})")
    return "\n".join(out)


format_goals = format_rows

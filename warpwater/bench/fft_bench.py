"""Benchmark :class:`warpwater.waves.fft.FFT2D` inverse transforms against a library FFT.

Baselines, measured in the same run on the same input: on CPU ``numpy.fft.ifft2`` on
complex64 (and ``scipy.fft.ifft2`` with ``workers=1`` when scipy is importable); on CUDA
``torch.fft.ifft2`` (cuFFT) when torch is importable. Times are medians over ``repeats``
calls after warm-up: on CPU wall time around each call followed by
``wp.synchronize_device``; on CUDA the time between CUDA events recorded around each call
(so host launch overhead counts whenever the GPU waits for it). On CUDA the Warp plan is
also timed replaying a CUDA graph of one call (case suffix ``-graph``), which is how the
ocean runs it per frame, and so is torch (``torch.fft.ifft2-graph``, a ``torch.cuda.CUDAGraph``
of one call into a static output): the runner rows compare graph with graph.

:func:`run` adapts the rows to the ``warpwater.bench.runner`` harness (area ``fft``).

Errors are relative L2 errors ||y - y_ref|| / ||y_ref|| against ``numpy.fft.ifft2`` in
float64 of the same complex64 input.

Usage::

    python -m warpwater.bench.fft_bench --device cpu
    python -m warpwater.bench.fft_bench --device cuda:0 --sizes 256 512 --batches 1 4
    python -m warpwater.bench.fft_bench --device cuda:0 --tune     # tile rows / block_dim sweep
"""

import argparse
import logging
import time

import numpy as np
import warp as wp

from ..core import resolve_device
from ..waves.fft import FFT2D


def _random_spectrum(rng: np.random.Generator, batch: int, n: int) -> np.ndarray:
    return (rng.standard_normal((batch, n, n)) + 1j * rng.standard_normal((batch, n, n))).astype(np.complex64)


def _to_warp(x: np.ndarray, device) -> wp.array:
    return wp.array(np.stack([x.real, x.imag], axis=-1).astype(np.float32), dtype=wp.vec2f, device=device)


def _from_warp(a: wp.array) -> np.ndarray:
    v = a.numpy().astype(np.float64)
    return v[..., 0] + 1j * v[..., 1]


def _rel_l2(y: np.ndarray, ref: np.ndarray) -> float:
    return float(np.linalg.norm(y - ref) / np.linalg.norm(ref))


def time_warp_ms(fn, device, repeats: int, warmup: int = 3) -> float:
    """Median time [ms] of ``fn()`` on a Warp device (CUDA events on GPU, wall clock on CPU)."""
    for _ in range(warmup):
        fn()
    wp.synchronize_device(device)
    if device.is_cuda:
        events = [(wp.Event(device, enable_timing=True), wp.Event(device, enable_timing=True)) for _ in range(repeats)]
        with wp.ScopedDevice(device):
            for start, end in events:
                wp.record_event(start)
                fn()
                wp.record_event(end)
        wp.synchronize_device(device)
        times = [wp.get_event_elapsed_time(start, end) for start, end in events]
    else:
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn()
            wp.synchronize_device(device)
            times.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(times))


def time_host_ms(fn, repeats: int, warmup: int = 2) -> float:
    """Median wall time [ms] of a synchronous host function."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(times))


_NOTED: list = []  # the missing-torch note is printed once


def _torch_baselines(x: np.ndarray, device, repeats: int) -> list:
    """[(name, ms, result)] of torch.fft.ifft2 on ``device``: launched eagerly, and replayed from a
    ``torch.cuda.CUDAGraph`` into a static output (``-graph``; the fair match of Warp's graph
    case), both timed with CUDA events; [] without torch or CUDA. A failed capture is reported,
    and the eager baseline kept."""
    try:
        import torch
    except Exception as exc:  # ImportError, or a broken CUDA install's OSError
        if device.is_cuda and not _NOTED:
            _NOTED.append(True)
            print(f"fft: no torch baseline: {type(exc).__name__}: {exc}")
        return []
    if not torch.cuda.is_available():
        return []
    from .torch_ocean import capture_graph, events_ms

    tdev = torch.device(f"cuda:{device.ordinal}")
    with torch.cuda.device(tdev):
        xt = torch.from_numpy(x).to(tdev)
        out = torch.empty_like(xt)
        ms = events_ms(torch, lambda: torch.fft.ifft2(xt, out=out), repeats)
        found = [("torch.fft.ifft2", ms, out.cpu().numpy().astype(np.complex128))]
        try:
            graph = capture_graph(torch, lambda: torch.fft.ifft2(xt, out=out))
            out.zero_()
            ms = events_ms(torch, graph.replay, repeats)
            found.append(("torch.fft.ifft2-graph", ms, out.cpu().numpy().astype(np.complex128)))
        except Exception as exc:  # keep the eager baseline, say why the graph one is missing
            print(f"fft: torch CUDA-graph baseline failed: {type(exc).__name__}: {exc}")
    return found


def _cpu_baselines(x: np.ndarray, repeats: int):
    out = [("numpy.fft.ifft2", time_host_ms(lambda: np.fft.ifft2(x), repeats), np.fft.ifft2(x))]
    try:
        import scipy.fft
    except ImportError:
        return out
    f = lambda: scipy.fft.ifft2(x, workers=1)  # noqa: E731
    out.append(("scipy.fft.ifft2(workers=1)", time_host_ms(f, repeats), f()))
    return out


def bench_fft(device=None, sizes=(128, 256, 512, 1024), batches=(1, 4), repeats: int = 20,
              methods=("auto",), seed: int = 0) -> list[dict]:
    """Time ``FFT2D.inverse`` beside a library baseline for each size and batch.

    Returns:
        One dict per (n, batch, Warp case, baseline) with keys ``case`` (``warp-<method>``,
        ``-graph`` when replayed from a CUDA graph), ``n``, ``batch``, ``device``, ``ms``
        [ms], ``baseline``, ``baseline_ms`` [ms], ``ratio`` (ms / baseline_ms),
        ``rel_l2_error`` (Warp result vs float64 numpy) and ``baseline_rel_l2_error``.
        ``baseline`` is None (and its fields NaN) where no baseline is available.
    """
    device = resolve_device(device)
    rng = np.random.default_rng(seed)
    rows = []
    for n in sizes:
        for batch in batches:
            x = _random_spectrum(rng, batch, n)
            ref = np.fft.ifft2(x.astype(np.complex128))
            if device.is_cuda:
                baselines = _torch_baselines(x, device, repeats)
            else:
                baselines = _cpu_baselines(x, repeats)
            if not baselines:
                baselines = [(None, float("nan"), None)]
            src = _to_warp(x, device)
            for method in methods:
                plan = FFT2D(n, batch, device=device, method=method)
                dst = wp.empty_like(src)
                cases = [(f"warp-{plan.method}", lambda plan=plan, dst=dst: plan.inverse(src, dst))]
                if device.is_cuda:
                    plan.inverse(src, dst)  # record the launches before capture
                    with wp.ScopedCapture(device) as capture:
                        plan.inverse(src, dst)
                    graph = capture.graph
                    cases.append((f"warp-{plan.method}-graph", lambda graph=graph: wp.capture_launch(graph)))
                for case, fn in cases:
                    ms = time_warp_ms(fn, device, repeats)
                    err = _rel_l2(_from_warp(dst), ref)
                    for name, base_ms, base_y in baselines:
                        rows.append({
                            "case": case, "n": n, "batch": batch, "device": str(device), "ms": ms,
                            "baseline": name, "baseline_ms": base_ms,
                            "ratio": ms / base_ms if name is not None else float("nan"),
                            "rel_l2_error": err,
                            "baseline_rel_l2_error": _rel_l2(base_y, ref) if base_y is not None else float("nan"),
                        })
    return rows


def tune_tile(device=None, sizes=(64, 128, 256, 512, 1024), batches=(1, 4), rows_options=(1, 2, 4, 8),
              ept_options=(4, 8, 16), repeats: int = 50) -> list[dict]:
    """Sweep ``tile_rows`` and elements per thread (``block_dim = n / ept``) of the tile path.

    On CUDA each configuration is timed replaying a CUDA graph of one inverse; failures
    (an unsupported cuFFTDx size, too much shared memory) are reported, not raised.
    """
    device = resolve_device(device)
    rng = np.random.default_rng(1)
    out = []
    for n in sizes:
        for batch in batches:
            x = _random_spectrum(rng, batch, n)
            ref = np.fft.ifft2(x.astype(np.complex128))
            src = _to_warp(x, device)
            dst = wp.empty_like(src)
            for rows in rows_options:
                for ept in ept_options if device.is_cuda else (n,):
                    rec = {"n": n, "batch": batch, "rows": rows, "block_dim": n // ept, "ms": float("nan"),
                           "rel_l2_error": float("nan"), "error": None}
                    try:
                        plan = FFT2D(n, batch, device=device, method="tile", tile_rows=rows,
                                     block_dim=n // ept if device.is_cuda else None)
                        plan.inverse(src, dst)
                        fn = lambda plan=plan: plan.inverse(src, dst)  # noqa: E731
                        if device.is_cuda:
                            with wp.ScopedCapture(device) as capture:
                                plan.inverse(src, dst)
                            fn = lambda graph=capture.graph: wp.capture_launch(graph)  # noqa: E731
                        rec["ms"] = time_warp_ms(fn, device, repeats)
                        rec["rel_l2_error"] = _rel_l2(_from_warp(dst), ref)
                    except Exception as exc:  # report and go on with the sweep
                        rec["error"] = f"{type(exc).__name__}: {str(exc).splitlines()[0][:120]}"
                    out.append(rec)
    return out


def format_table(rows: list[dict]) -> str:
    """Plain-text table of :func:`bench_fft` rows."""
    head = (f"{'case':<22} {'n':>5} {'B':>2} {'ms':>9} {'baseline':<27} {'base ms':>9} {'ratio':>6} "
            f"{'rel L2':>9} {'base L2':>9}")
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r['case']:<22} {r['n']:>5} {r['batch']:>2} {r['ms']:>9.3f} {str(r['baseline']):<27} "
                     f"{r['baseline_ms']:>9.3f} {r['ratio']:>6.2f} {r['rel_l2_error']:>9.2e} "
                     f"{r['baseline_rel_l2_error']:>9.2e}")
    return "\n".join(lines)


def run(device=None, repeats=10, quick=False) -> list[dict]:
    """Rows in the ``warpwater.bench.runner`` format (area ``fft``; one baseline a case: the
    torch graph replay for Warp's ``-graph`` case where there is one, else the first)."""
    sizes = (128, 256) if quick else (128, 256, 512, 1024)
    found = bench_fft(device, sizes=sizes, batches=(1, 4), repeats=repeats)
    rows, seen = [], set()
    for r in found:
        key = (r["case"], r["n"], r["batch"])
        graph_base = [q for q in found if (q["case"], q["n"], q["batch"]) == key
                      and str(q["baseline"]).endswith("-graph")]
        if key in seen or (r["case"].endswith("-graph") and graph_base and r is not graph_base[0]):
            continue
        seen.add(key)
        rows.append({"area": "fft", "case": r["case"], "quality": r["batch"], "quality_name": "batch",
                     "size": r["n"], "device": r["device"], "ms": r["ms"], "baseline": r["baseline"],
                     "baseline_ms": r["baseline_ms"], "speedup": r["baseline_ms"] / r["ms"],
                     "error": r["rel_l2_error"], "error_metric": "rel L2 vs numpy float64 ifft2"})
    return rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default=None, help="Warp device, e.g. cpu or cuda:0 (default: Warp's current)")
    parser.add_argument("--sizes", type=int, nargs="+", default=[128, 256, 512, 1024])
    parser.add_argument("--batches", type=int, nargs="+", default=[1, 4])
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--methods", nargs="+", default=["auto"], help="auto, tile, stockham")
    parser.add_argument("--tune", action="store_true", help="sweep tile rows / block_dim instead")
    args = parser.parse_args(argv)

    wp.config.log_level = logging.WARNING  # no per-module load lines
    wp.init()
    device = resolve_device(args.device)
    print(f"device: {device} ({device.name}), warp {wp.__version__}")
    if args.tune:
        for r in tune_tile(device, sizes=args.sizes, batches=args.batches, repeats=max(args.repeats, 20)):
            status = r["error"] or f"{r['ms']:.4f} ms  err {r['rel_l2_error']:.1e}"
            print(f"n={r['n']:5d} B={r['batch']} rows={r['rows']} block_dim={r['block_dim']:4d}: {status}")
        return
    print(format_table(bench_fft(device, args.sizes, args.batches, args.repeats, tuple(args.methods))))


if __name__ == "__main__":
    main()

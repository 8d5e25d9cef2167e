"""Device-synchronised timing: the median of repeats after warm-up."""

import statistics
import time

import warp as wp


def time_ms(fn, device=None, repeats: int = 10, warmup: int = 2) -> float:
    """Median wall time of ``fn()`` [ms], with the device synchronised before and after each call."""
    for _ in range(warmup):
        fn()
    wp.synchronize_device(device)
    samples = []
    for _ in range(max(1, repeats)):
        wp.synchronize_device(device)
        t0 = time.perf_counter()
        fn()
        wp.synchronize_device(device)
        samples.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(samples)


def time_host_ms(fn, repeats: int = 10, warmup: int = 1) -> float:
    """Median wall time of a host (numpy) baseline [ms]."""
    for _ in range(warmup):
        fn()
    samples = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        fn()
        samples.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(samples)


def goal_lines(rows, measured) -> str:
    """One line per row with a goal, ``goal CASE N=Q: <measured(row)>: pass|FAIL|n/a`` (n/a: the
    goal's device is not this one), and one per failed piece, ``failure CASE N=Q: reason``;
    '' when there are none. ``measured(row)`` says what was measured against what."""
    lines = []
    for r in rows:
        if r.get("goal"):
            ok = {True: "pass", False: "FAIL", None: "n/a"}[r.get("pass")]
            lines.append(f"goal {r['case']} N={r['quality']}: {measured(r)}: {ok}")
        if r.get("failure"):
            lines.append(f"failure {r['case']} N={r['quality']}: {r['failure']}")
    return "\n".join(lines)

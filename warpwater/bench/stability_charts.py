"""The stability report's figures (docs/stability_*.png), one per measured section of
:func:`warpwater.bench.stability.run_stability`; the dynamic-wave sections' own figures come from
:func:`warpwater.bench.stability_dynamic.charts`."""

import os

from ..core import atomic_output
from . import stability_dynamic


def charts(sections, out_dir) -> list[str]:
    """One PNG per measured section (matplotlib Agg); [] when matplotlib is missing."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return []
    written = []

    def save(fig, key):
        path = os.path.join(out_dir, f"stability_{key}.png")
        fig.tight_layout()
        with atomic_output(path, "chart") as tmp:
            fig.savefig(tmp, format="png", dpi=100)
        plt.close(fig)
        written.append(path)

    by = {s["key"]: s for s in sections}
    s = by.get("gerstner_folding")
    if s and s["rows"]:
        fig, ax = plt.subplots(figsize=(5.5, 3.6))
        for c in sorted({r[0] for r in s["rows"]}):
            g = [r for r in s["rows"] if r[0] == c]
            ax.plot([r[1] for r in g], [r[2] for r in g], "o-", label=f"{c} waves")
        xs = [r[1] for r in s["rows"]]
        ax.plot([min(xs), max(xs)], [1 - min(xs), 1 - max(xs)], "k--", lw=1, label="bound 1 - S")
        ax.axhline(0.0, color="r", lw=0.8)
        ax.set_xlabel("S = sum Q k A")
        ax.set_ylabel("min Jacobian")
        ax.legend(fontsize=7)
        save(fig, "gerstner_folding")
    s = by.get("sines_spikiness")
    if s and s["rows"]:
        fig, ax = plt.subplots(figsize=(5.5, 3.6))
        for v in dict.fromkeys(r[0] for r in s["rows"]):
            g = [r for r in s["rows"] if r[0] == v]
            ax.plot([r[1] for r in g], [r[2] for r in g], "o-", label=f"max slope, {v}")
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.set_xlabel("octaves")
        ax.set_ylabel("max |grad h|")
        ax.legend(fontsize=7)
        save(fig, "sines_spikiness")
    s = by.get("fft_tiling")
    if s and s["rows"]:
        fig, ax = plt.subplots(figsize=(5.5, 3.6))
        ax.bar([r[0] for r in s["rows"]], [r[2] for r in s["rows"]])
        ax.set_xlabel("cascades")
        ax.set_ylabel("corr at patch period")
        save(fig, "fft_tiling")
    s = by.get("far_precision")
    if s and s["rows"]:
        fig, ax = plt.subplots(figsize=(5.5, 3.6))
        d = [max(r[0], 1.0) for r in s["rows"]]
        for i, name in ((1, "sines"), (2, "Gerstner"), (3, "FFT periodic lookup")):
            ax.plot(d, [max(r[i], 1e-9) for r in s["rows"]], "o-", label=name)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("distance from origin [m] (0 drawn at 1)")
        ax.set_ylabel("relative height error")
        ax.legend(fontsize=7)
        save(fig, "far_precision")
    s = by.get("flow_stretch")
    if s and s["rows"]:
        fig, ax = plt.subplots(figsize=(5.5, 3.6))
        ax.loglog([r[0] for r in s["rows"]], [r[1] for r in s["rows"]], "o-", label="measured")
        ax.loglog([r[0] for r in s["rows"]], [r[2] for r in s["rows"]], "k--", lw=1, label="theory")
        ax.axhline(0.5, color="r", lw=0.8)
        ax.set_xlabel("cycle T [s]")
        ax.set_ylabel("max lookup stretch")
        ax.legend(fontsize=7)
        save(fig, "flow_stretch")
    s = by.get("ssr_misses")
    if s and s["rows"]:
        fig, ax = plt.subplots(figsize=(5.5, 3.6))
        for occ in ("no", "yes"):
            g = [r for r in s["rows"] if r[1] == occ]
            ax.plot([r[0] for r in g], [r[4] for r in g], "o-", label=f"occluder: {occ}")
        ax.set_xlabel("camera target y [m] (lower = box nearer the top edge)")
        ax.set_ylabel("SSR miss fraction")
        ax.legend(fontsize=7)
        save(fig, "ssr_misses")
    s = by.get("ssr_budget")
    if s and s["rows"]:
        fig, ax = plt.subplots(figsize=(5.5, 3.6))
        for frame in dict.fromkeys(r[0] for r in s["rows"]):
            g = [r for r in s["rows"] if r[0] == frame and r[1] != "none"]
            full = [r for r in s["rows"] if r[0] == frame][-1][2]
            ax.semilogx([r[1] for r in g], [r[2] / full for r in g], "o-", label=frame)
        ax.set_xlabel("max_iterations (cells a Hi-Z ray may visit)")
        ax.set_ylabel("SSR hits / hits without a budget")
        ax.legend(fontsize=7)
        save(fig, "ssr_budget")
    s = by.get("body_sample_error")
    if s and s["rows"]:
        fig, ax = plt.subplots(figsize=(5.5, 3.6))
        ax.loglog([r[1] for r in s["rows"]], [max(r[2], 1e-9) for r in s["rows"]], "o-")
        ax.set_xlabel("samples per body")
        ax.set_ylabel("force error / (rho g V)")
        save(fig, "body_sample_error")
    stability_dynamic.charts(by, save, plt)
    return written

"""The picture of README's "Non-smooth surfaces": a radial section through lenslet arrays.

Along the x axis of a square array of convex and one of concave spherical lenslets (R 2 mm,
pitch 1 mm, sampled at the seed's 1E6 spacing), the tool-center heights tpkern finds (the
envelope, tpkern.method.envelope), the profile the nose cuts from them (its lower envelope
over every position) and the surface: where the nose cannot reach into a valley, material
stays (the cusps); over the ridges it rolls on the corner.

    python bench/nonsmooth_picture.py docs/nonsmooth_lenslets.png
"""
from __future__ import annotations

import sys

import numpy as np


def section(surface, tool_radius: float = 0.5, spacing: float = 0.0213):
    import tpkern
    from tpkern.method.envelope import FlankFits, envelope_heights
    from tpkern.surfaces.sampling import cartesian_disc

    xy, _ = cartesian_disc(3.6, spacing=spacing)
    fits = FlankFits.of(surface.sample(xy))
    x = np.linspace(-0.5, 3.5, 4000)  # the nose's reach beyond the part shown, both sides
    query = np.column_stack([x, np.zeros_like(x)])
    env = envelope_heights(fits, query, tpkern.Tool(tool_radius))
    # the cut: the nose's lowest point over every position within reach
    d = x[:, None] - x[None, :]
    nose = env.z[None, :] - np.sqrt(np.clip(tool_radius ** 2 - d ** 2, 0.0, None))
    cut = np.where(np.abs(d) < tool_radius, nose, np.inf).min(axis=1)
    shown = (x >= 0.05) & (x <= 3.0)
    return (x[shown], surface.height(x, 0 * x)[shown], (env.z - tool_radius)[shown],
            cut[shown], env.kind[shown])


def main(out: str = "docs/nonsmooth_lenslets.png") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import tpkern
    from tpkern.surfaces.analytic import LensletArray

    tpkern.init("cpu")
    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True,
                             gridspec_kw={"height_ratios": [3, 2]})
    for column, (convex, name) in enumerate([(True, "convex lenslets (valleys)"),
                                             (False, "concave lenslets (ridges)")]):
        x, z, tip, cut, kind = section(LensletArray(1.0, 2.0, "square", convex))
        top, bottom = axes[0, column], axes[1, column]
        top.plot(x, z * 1e3, "k", lw=1.2, label="surface")
        top.plot(x, tip * 1e3, "C0--", lw=0.8, label="tool center − r_T (the path's Z)")
        top.plot(x, cut * 1e3, "C1", lw=1.0, label="what the nose cuts")
        corner = kind == 1
        top.plot(x[corner], tip[corner] * 1e3, "C3.", ms=2, label="contact at a ridge's corner")
        top.set_title(f"{name}: R 2 mm, pitch 1 mm, r_T 0.5 mm", fontsize=10)
        top.set_ylabel("height, µm")
        top.legend(loc="lower left", fontsize=8)
        stays = (cut - z) * 1e3
        bottom.fill_between(x, 0, stays, color="C1", alpha=0.5)
        bottom.set_ylabel("material left, µm")
        bottom.set_xlabel("x along the section (y = 0), mm")
        top_of = max(1.1 * stays.max(), 0.5)  # the ridges' side: nothing stays but scallops
        bottom.set_ylim(-0.1 * top_of, top_of)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(*sys.argv[1:])

"""PNG pictures of a tool path: its height over XY, and its error against an exact path."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .io.atomic import atomic_path
from .types import ToolPath

MAX_DOTS = 60_000  # a scatter of more dots only slows the drawing


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _every(n: int) -> np.ndarray:
    """A fixed random subset: a regular stride on a spiral draws false spokes."""
    if n <= MAX_DOTS:
        return np.arange(n)
    return np.sort(np.random.default_rng(0).choice(n, MAX_DOTS, replace=False))


def plot_toolpath_z(path: ToolPath, out: Path, title: str = "Tool path") -> None:
    """Machine Z (tool tip) over the tool-center XY, colour-coded, mm."""
    plt = _pyplot()
    pick = _every(len(path))
    fig, ax = plt.subplots(figsize=(6.4, 5.4), dpi=110)
    dots = ax.scatter(path.x[pick], path.y[pick], c=path.Z[pick], s=1.5, cmap="viridis")
    fig.colorbar(dots, ax=ax, label="Z, tool tip [mm]")
    ax.set(xlabel="x [mm]", ylabel="y [mm]", aspect="equal",
           title=f"{title}: {len(path):,} points, feed {path.spiral.feed} mm/rev")
    _save(fig, out)


def plot_toolpath_error(path: ToolPath, exact_z: np.ndarray, out: Path,
                        title: str = "Tool-path error") -> None:
    """Z - exact in nm: a map over XY and the envelope against the radius."""
    plt = _pyplot()
    error_nm = (path.z - exact_z) * 1e6
    pick = _every(len(path))
    fig, (ax_map, ax_r) = plt.subplots(1, 2, figsize=(11, 4.6), dpi=110)
    limit = float(np.abs(error_nm).max()) or 1.0
    dots = ax_map.scatter(path.x[pick], path.y[pick], c=error_nm[pick], s=1.5, cmap="coolwarm",
                          vmin=-limit, vmax=limit)
    fig.colorbar(dots, ax=ax_map, label="Z - exact [nm]")
    ax_map.set(xlabel="x [mm]", ylabel="y [mm]", aspect="equal", title=title)
    rho = np.hypot(path.x, path.y)
    ax_r.plot(rho[pick], np.abs(error_nm[pick]), ",", color="tab:blue", alpha=0.5)
    ax_r.set(xlabel="radius [mm]", ylabel="|Z - exact| [nm]",
             title=f"e_max {np.abs(error_nm).max():.3f} nm, "
                   f"e_mean {np.abs(error_nm).mean():.3f} nm")
    ax_r.grid(alpha=0.3)
    fig.tight_layout()
    _save(fig, out)


def _save(fig, out: Path) -> None:
    plt = _pyplot()
    with atomic_path(out) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def plot_form_error(xy: np.ndarray, error_mm: np.ndarray, out: Path, title: str = "Form error",
                    band: float | None = None) -> None:
    """Form error map over XY (colour bar in nm) with the section at Y = 0 beneath it."""
    plt = _pyplot()
    nm = np.asarray(error_mm) * 1e6
    ok = np.isfinite(nm)
    pick = _every(int(ok.sum()))
    x, y, v = xy[ok, 0][pick], xy[ok, 1][pick], nm[ok][pick]
    fig, (ax_map, ax_cut) = plt.subplots(2, 1, figsize=(6.4, 8.0), dpi=110,
                                         gridspec_kw={"height_ratios": [3, 1.3]})
    limit = float(np.nanmax(np.abs(nm))) or 1.0
    dots = ax_map.scatter(x, y, c=v, s=2.0, cmap="RdBu_r", vmin=-limit, vmax=limit)
    fig.colorbar(dots, ax=ax_map, label="form error [nm]")
    pv = float(np.nanmax(nm) - np.nanmin(nm))
    rms = float(np.sqrt(np.nanmean((nm - np.nanmean(nm)) ** 2)))
    ax_map.set(xlabel="x [mm]", ylabel="y [mm]", aspect="equal",
               title=f"{title}: PV {pv:.1f} nm, RMS {rms:.1f} nm")
    band = band or 0.6 * float(np.median(np.diff(np.unique(np.round(xy[:, 1], 9))))) or 0.01
    section = ok & (np.abs(xy[:, 1]) <= band)
    order = np.argsort(xy[section, 0])
    ax_cut.plot(xy[section, 0][order], nm[section][order], lw=0.8)
    ax_cut.set(xlabel="x [mm] (section at y = 0)", ylabel="[nm]")
    ax_cut.grid(alpha=0.3)
    fig.tight_layout()
    _save(fig, out)

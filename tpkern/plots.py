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
    # plain tick labels: an offset ("1e-8 + 1.2e2") hides the value a reader came for
    matplotlib.rcParams["axes.formatter.useoffset"] = False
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


def plot_fts_table(table, out: Path) -> None:
    """The FTS table as it is stored (offset over theta and r, um) beside the same offsets
    over the workpiece's XY."""
    plt = _pyplot()
    um = table.dz * 1e3
    limit = float(np.abs(um).max()) or 1.0
    fig, (ax_table, ax_xy) = plt.subplots(1, 2, figsize=(11.0, 4.8), dpi=110,
                                          layout="constrained")
    r, theta = table.radii, table.theta_deg
    image = ax_table.imshow(um, origin="lower", aspect="auto", cmap="RdBu_r", vmin=-limit,
                            vmax=limit, extent=(theta[0], 360.0, r[0], r[-1]))
    ax_table.set(xlabel="theta [deg]", ylabel="r [mm]",
                 title=f"The table: {len(r)} rings x {table.n_theta}, stroke "
                       f"{np.ptp(um):.4g} um")
    angles = np.radians(np.append(theta, 360.0))
    rr, tt = np.meshgrid(r, angles, indexing="ij")
    ax_xy.pcolormesh(rr * np.cos(tt), rr * np.sin(tt), np.column_stack([um, um[:, :1]]),
                     cmap="RdBu_r", vmin=-limit, vmax=limit, shading="gouraud")
    ax_xy.set(xlabel="x [mm]", ylabel="y [mm]", aspect="equal",
              title="dz over the workpiece (theta from +x, ccw)")
    fig.colorbar(image, ax=[ax_table, ax_xy], label="dz [um]")
    _save(fig, out)


def plot_tool_edge(edge, out: Path, title: str = "Tool edge") -> None:
    """The edge's radius error delta(phi) (nm) over the contact angle, its samples as dots."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 3.8), dpi=110)
    pick = _every(len(edge.angles))
    ax.plot(np.degrees(edge.angles[pick]), edge.deltas[pick] * 1e6, ".", ms=2, alpha=0.4,
            label="samples")
    phi = np.linspace(edge.angles[0], edge.angles[-1], 1000)
    ax.plot(np.degrees(phi), edge.delta(phi) * 1e6, lw=1.5, label="delta(phi), smoothed")
    low, high = np.degrees(edge.reach)
    ax.axvspan(low, high, color="0.9", zorder=0, label="reach (included angle)")
    ax.set(xlabel="contact angle phi [deg] (0: tool axis, + towards +X)",
           ylabel="radius error [nm]", title=f"{title}: nominal radius {edge.radius:.4f} mm")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    _save(fig, out)

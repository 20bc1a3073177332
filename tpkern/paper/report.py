"""`tpkern validate --all`: the seed paper's Tables 1-5 and Figs. 6, 9, 10, recomputed.

Every case is built with numpy from the paper's definitions (disc-12 clouds for the tool
paths, r <= 10 mm for the normals), run through tpkern, and compared with its exact answer;
our figures stand beside the paper's, with tpkern's cubic and high-order modes added. The
report is Markdown with PNG figures, written under a temporary name and renamed.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from ..errors import CloudGeometryError
from ..io.atomic import atomic_path
from ..io.resample import resample_to_grid
from ..method.normals import estimate_normals, quadratic_fit_normals
from ..method.scan import triangulation_normals
from ..pipeline.memory import generate_toolpath
from ..surfaces.analytic import CosineSurface, rake_projected_normal
from ..surfaces.sampling import cartesian_disc, halton_disc, spiral_scan
from ..types import Spiral
from .accuracy import (
    inverse_offset,
    path_errors,
    z0_cloud,
    z0_tool_center_height,
    z1_cloud,
)
from .tables import SEED_TABLES, TABLE1, TABLE4, TABLE5


@dataclass(frozen=True)
class Sizes:
    """Cloud sizes of one report: the paper's, or a quick set for tests."""

    table1: float = 4e6
    table1_skewed: tuple = (0.15, 0.001)
    table2: float = 4e6
    table3: tuple = (2.5e5, 1e6, 4e6, 16e6)
    table4: tuple = (2.5e5, 1e6, 4e6, 16e6)
    table5: float = 4e6
    fig6: tuple = (1e6, 4e6)
    fig6_k: tuple = tuple(range(3, 21))
    fig9: float = 1e6
    fig10: float = 4e6
    spiral_step: float = 0.0087
    noise: float = 1e6
    noise_sigmas: tuple = (0.0, 1.0, 2.0, 5.0)
    smooth_radius: float = 0.4
    feed: float = 0.01
    angle_step: float = 1.0
    rake_points: float = 1e6
    rakes: tuple = (-30.0, -25.0, -10.0, -5.0, 0.0, 5.0)

    def spiral(self, r_out: Optional[float] = 10.0) -> Spiral:
        return Spiral(r_out=r_out, feed=self.feed, angle_step=self.angle_step)


QUICK = Sizes(table1=4e4, table1_skewed=(0.5, 0.01), table2=4e4, table3=(2.5e4,),
              table4=(2.5e4,), table5=4e4, fig6=(4e4,), fig6_k=(3, 5, 9), fig9=4e4,
              fig10=4e4, spiral_step=0.09, noise=4e4, noise_sigmas=(0.0, 2.0),
              smooth_radius=0.8, feed=0.1, angle_step=4.0, rake_points=4e4,
              rakes=(-25.0, 0.0, 5.0))


def _fmt(value: float) -> str:
    return f"{value:.4g}" if abs(value) >= 1e-3 or value == 0 else f"{value:.4e}"


def _row(*cells) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def _errors(path, exact, mask=None) -> tuple[float, float, float]:
    e = path_errors(path.z, exact, mask)
    return e["e_max"], e["e_mean"], e["sigma"]


def _triple(values) -> str:
    return " / ".join(_fmt(v) for v in values)


# -- normals --------------------------------------------------------------------------------
def _normal_clouds(n_points: float):
    """z1 b = 3 sampled in r <= 10 mm: Cartesian and Halton, with exact normals."""
    surface = CosineSurface(3.0)
    xy, _ = cartesian_disc(10.0, n_points=n_points)
    halton = halton_disc(10.0, int(n_points))
    return surface, {"Cartesian": surface.sample(xy), "Halton": surface.sample(halton)}


def _mean_angle(surface, points, normals, inner: float = 9.5) -> float:
    exact = surface.normal(points[:, 0], points[:, 1])
    keep = np.hypot(points[:, 0], points[:, 1]) <= inner  # one-sided stencils at the rim
    cosine = np.clip(np.einsum("ij,ij->i", normals[keep], exact[keep]), -1.0, 1.0)
    return float(np.degrees(np.arccos(cosine)).mean())


def _plane_fit_angle(surface, points, k: int) -> float:
    """Mean angle error of plane-fit normals, NaN where the stencil is collinear (k_n = 3 on
    a grid: the point and two opposite neighbours)."""
    flags = np.zeros(points.shape[0], dtype=np.int32)
    normals = estimate_normals(points, k, flags=flags)
    if flags.any():
        return float("nan")
    return _mean_angle(surface, points, normals)


def _quadratic_fit_angle(surface, points, k: int) -> float:
    """Mean angle error of quadratic-fit normals, NaN where the stencil admits no quadratic
    (k_n = 6...8 on a grid)."""
    try:
        return _mean_angle(surface, points, quadratic_fit_normals(points, k))
    except CloudGeometryError:
        return float("nan")


def table1(sizes: Sizes) -> list[str]:
    surface, clouds = _normal_clouds(sizes.table1)
    ours = {
        "Cartesian, plane fit, k_n = 5": _mean_angle(
            surface, clouds["Cartesian"], estimate_normals(clouds["Cartesian"], 5)),
        "Cartesian, plane fit, k_n = 6": _mean_angle(
            surface, clouds["Cartesian"], estimate_normals(clouds["Cartesian"], 6)),
        "Halton, plane fit, k_n = 5": _mean_angle(
            surface, clouds["Halton"], estimate_normals(clouds["Halton"], 5)),
    }
    step = sizes.spiral_step
    scan = surface.sample(spiral_scan(10.0, step, step))
    grid = resample_to_grid(scan, step)
    key = "Cartesian from spiral dr = ds = 8.7 um, plane fit, k_n = 13"
    ours[key] = _mean_angle(surface, grid.points, estimate_normals(grid.points, 13))
    key = "spiral dr = ds = 8.7 um, triangulation-weighted"
    ours[key] = _mean_angle(surface, scan, triangulation_normals(scan))
    dr, ds = sizes.table1_skewed
    skewed = surface.sample(spiral_scan(10.0, dr, ds))
    key = "spiral dr = 0.15 mm, ds = 1 um (skewed), triangulation-weighted"
    ours[key] = _mean_angle(surface, skewed, triangulation_normals(skewed))
    extra = {
        "Cartesian, quadratic fit, k_n = 9 (tpkern)": _mean_angle(
            surface, clouds["Cartesian"], quadratic_fit_normals(clouds["Cartesian"], 9)),
        "Halton, quadratic fit, k_n = 9 (tpkern)": _mean_angle(
            surface, clouds["Halton"], quadratic_fit_normals(clouds["Halton"], 9)),
    }
    lines = [f"## Table 1 — normals: mean angle error (z1 b = 3, {sizes.table1:.2g} points, "
             "r ≤ 9.5 mm of a 10 mm disc)", "",
             _row("method", "tpkern [deg]", "paper [deg]"), _row("---", "---", "---")]
    lines += [_row(name, f"{value:.4e}", f"{TABLE1[name]:.4e}") for name, value in ours.items()]
    lines += [_row(name, f"{value:.4e}", "—") for name, value in extra.items()]
    return lines + [""]


def figure6(sizes: Sizes, out_dir: Path) -> list[str]:
    from ..plots import _pyplot, _save

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.6), dpi=110)
    table = {}
    for n in sizes.fig6:
        surface, clouds = _normal_clouds(n)
        for name, points in clouds.items():
            plane = [_plane_fit_angle(surface, points, k) for k in sizes.fig6_k]
            ax.semilogy(sizes.fig6_k, plane, "o-", ms=3, label=f"{name} {n:.2g}, plane fit")
            table[(name, n, "plane")] = plane
            ks = [k for k in sizes.fig6_k if k >= 6]
            if ks:
                quad = [_quadratic_fit_angle(surface, points, k) for k in ks]
                ax.semilogy(ks, quad, "s--", ms=3,
                            label=f"{name} {n:.2g}, quadratic fit (tpkern)")
                table[(name, n, "quadratic")] = quad
    ax.set(xlabel="neighbours k_n (the point included)", ylabel="mean angle error [deg]",
           title="Normals of z1 b = 3 against k_n (seed Fig. 6)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, out_dir / "fig6_normals_vs_k.png")
    best = {key: (sizes.fig6_k[int(np.nanargmin(v))] if key[2] == "plane"
                  else [k for k in sizes.fig6_k if k >= 6][int(np.nanargmin(v))], np.nanmin(v))
            for key, v in table.items()}
    lines = ["## Fig. 6 — mean normal angle error against k_n", "",
             "![normal angle error against k_n](fig6_normals_vs_k.png)", "",
             _row("cloud", "points", "fit", "best k_n", "its error [deg]"),
             _row("---", "---", "---", "---", "---")]
    lines += [_row(name, f"{n:.2g}", fit, k, f"{err:.4e}")
              for (name, n, fit), (k, err) in best.items()]
    lines += ["", "k_n = 3 on the Cartesian grid picks collinear stencils (no plane), k_n = 6...8 "
              "stencils that admit no quadratic: those are left out. "
              "The Cartesian plane fit has its minima at the symmetric stencils k_n = 5, 9 "
              "and 13, as in the paper (central differences), and there it matches or beats "
              "the quadratic fit in the mean; the Halton set has no such stencil, and there "
              "the quadratic fit is better by about two orders of magnitude at every k_n. "
              "What the mean hides is the rim, where every plane-fit stencil is one-sided and "
              "off by O(h): that is where a cubic path's error came from (Table 4).", ""]
    return lines


# -- tool paths -----------------------------------------------------------------------------
def table2(sizes: Sizes) -> list[str]:
    n = sizes.table2
    lines = [f"## Table 2 — z0, tilted plane, {n:.2g} points, ρ ≥ 0.5 mm (e_max / e_mean / σ, nm)",
             "", _row("α", "tpkern linear", "paper (linear)", "tpkern high-order"),
             _row("---", "---", "---", "---")]
    for alpha in (2.0, 5.0, 10.0):
        cloud = z0_cloud(alpha, n)
        cells = []
        for interp in ("linear", "high-order"):
            path = generate_toolpath(cloud, spiral=sizes.spiral(), interp=interp)
            exact = z0_tool_center_height(path.x, path.y, alpha, 1.0)
            cells.append(_errors(path, exact, np.hypot(path.x, path.y) >= 0.5))
        paper = SEED_TABLES.get(("z0", alpha, n))
        lines.append(_row(f"{alpha:g}°", _triple(cells[0]), _triple(paper) if paper else "—",
                          _triple(cells[1])))
    return lines + [""]


def table3(sizes: Sizes) -> list[str]:
    lines = ["## Table 3 — z1, linear interpolation, R_out = 10 mm (e_max / e_mean / σ, nm)", "",
             _row("b", "points", "tpkern", "paper"), _row("---", "---", "---", "---")]
    for b in (3.0, 1.0, 0.1):
        for n in sizes.table3:
            path = generate_toolpath(z1_cloud(b, n), spiral=sizes.spiral(), interp="linear")
            errors = _errors(path, CosineSurface(b).height(path.x, path.y))
            paper = SEED_TABLES.get(("z1", b, n))
            lines.append(_row(f"{b:g}", f"{n:.2g}", _triple(errors),
                              _triple(paper) if paper else "—"))
    return lines + [""]


def _z1_whole(sizes: Sizes, n: float, interp: str, normals: Optional[str] = None):
    path = generate_toolpath(z1_cloud(3.0, n), spiral=sizes.spiral(None), interp=interp,
                             normals=normals)
    return _errors(path, CosineSurface(3.0).height(path.x, path.y)), path.spiral.r_out


def table4(sizes: Sizes) -> list[str]:
    lines = ["## Table 4 — z1 b = 3, cubic interpolation (e_max / e_mean / σ, nm)", "",
             "tpkern's over the **whole** spiral up to the covered radius (≈ 11.95–11.99 mm of "
             "the 12 mm disc; the paper's R_out is 10 mm).", "",
             _row("points", "paper cubic", "tpkern cubic, plane-fit normals",
                  "tpkern cubic (quadratic-fit normals, the default)", "tpkern high-order"),
             _row("---", "---", "---", "---", "---")]
    for n in sizes.table4:
        plane, r_out = _z1_whole(sizes, n, "cubic", "plane-fit")
        quad, _ = _z1_whole(sizes, n, "cubic")
        high, _ = _z1_whole(sizes, n, "high-order")
        paper = TABLE4.get(n)
        lines.append(_row(f"{n:.2g} (R_out {r_out:.3f})", _triple(paper) if paper else "—",
                          _triple(plane), _triple(quad), _triple(high)))
    return lines + [""]


def _test_b(xy: np.ndarray, b: float = 3.0) -> np.ndarray:
    return inverse_offset(CosineSurface(b), xy)


def table5(sizes: Sizes) -> list[str]:
    n, step = sizes.table5, sizes.spiral_step
    surface = CosineSurface(3.0)
    cartesian = z1_cloud(3.0, n)
    halton = _test_b(halton_disc(12.0, int(n)))
    scan = _test_b(spiral_scan(12.0, step, step))
    resampled = resample_to_grid(scan, step).points
    cases = {"Cartesian": (cartesian, "plane-fit"), "Halton": (halton, "plane-fit"),
             "Cartesian from spiral": (resampled, "plane-fit"),
             "spiral, triangulation-weighted": (scan, "scan-triangulation")}
    lines = [f"## Table 5 — z1 b = 3, {n:.2g} points: grids and normals (e_max / e_mean / σ, "
             "nm)", "", "Cubic interpolation as in the paper (whole spiral, edge included), and "
             "tpkern's high-order mode on the same cloud.", "",
             _row("grid & normals", "paper (cubic)", "tpkern cubic", "tpkern high-order"),
             _row("---", "---", "---", "---")]
    for name, (cloud, normals) in cases.items():
        k = 13 if name == "Cartesian from spiral" else None
        cubic = generate_toolpath(cloud, spiral=sizes.spiral(None), interp="cubic",
                                  normals=normals, neighbours=k)
        high = generate_toolpath(cloud, spiral=sizes.spiral(None), interp="high-order")
        lines.append(_row(name, _triple(TABLE5[name]),
                          _triple(_errors(cubic, surface.height(cubic.x, cubic.y))),
                          _triple(_errors(high, surface.height(high.x, high.y)))))
    return lines + [""]


def figures9_10(sizes: Sizes, out_dir: Path) -> list[str]:
    from ..plots import _pyplot, _save

    plt = _pyplot()
    lines = []
    for fig_no, n in ((9, sizes.fig9), (10, sizes.fig10)):
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), dpi=110, sharey=False)
        for ax, radius in zip(axes, (2.0, 0.5)):
            for alpha in (2.0, 5.0, 10.0):
                cloud = z0_cloud(alpha, n)
                for interp, style in (("linear", "-"), ("high-order", ":")):
                    path = generate_toolpath(cloud, spiral=sizes.spiral(), interp=interp)
                    rho = np.hypot(path.x, path.y)
                    loop = (rho <= radius) & (rho > radius - sizes.feed)
                    e = (path.z - z0_tool_center_height(path.x, path.y, alpha, 1.0)) * 1e6
                    c = path.c[loop] - path.c[loop][0]
                    ax.plot(c, e[loop], style, lw=1,
                            label=f"α = {alpha:g}°, {interp}")
            ax.set(xlabel="C over one loop [deg]", ylabel="Z - exact [nm]",
                   title=f"z0, {n:.2g} points, loop at r = {radius} mm")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
        fig.tight_layout()
        name = f"fig{fig_no}_z0_loops_{n:.0e}.png".replace("+0", "")
        _save(fig, out_dir / name)
        lines += [f"## Fig. {fig_no} — z0 error over one loop, {n:.2g} points", "",
                  f"![z0 error along one loop]({name})", ""]
    lines += ["The linear error oscillates with C and grows towards the axis, as the paper "
              "shows; the high-order mode's is flat at a small fraction of it.", ""]
    return lines


def noise_table(sizes: Sizes) -> list[str]:
    """Tool-path error against height noise, with and without smoothing (z1 b = 1)."""
    surface = CosineSurface(1.0)
    xy, _ = cartesian_disc(12.0, n_points=sizes.noise)
    exact_normal = rake_projected_normal(surface.normal(*xy.T), *xy.T)
    clean = inverse_offset(surface, xy)
    inner = np.hypot(*clean[:, :2].T) < 11.0
    radius = sizes.smooth_radius
    lines = [f"## Noise — z1 b = 1, {sizes.noise:.2g} points, Gaussian height noise σ", "",
             "High-order mode, e_max over the whole spiral and (in brackets) inside ρ < 11.5 "
             "mm. The normals' error d only slides a tool center along the tool-center "
             "surface, so it enters the path height at second order, r_T d² / 2 (column 3, "
             "from the largest d), while the height noise enters about 1:1 (σ = 2 nm gives "
             f"e_mean ≈ 0.4 σ, e_max ≈ 2.4 σ). `--smooth {radius}` (biweight local "
             "polynomial fits on a lattice of step R / 3, blended at each point: degree 4 over R "
             "inside, bias O(R⁶); degree 6 over 3R where the disc is cut by the rim, bias "
             "O((3R)⁷)) removes most of the noise up to the rim; "
             "the σ = 0 row is the smoothing's own bias.", "",
             _row("σ [nm]", "mean normal error [deg]", "r_T d_max² / 2 [nm]",
                  "high-order e_max (inner) / e_mean [nm]",
                  f"smoothed R = {radius} mm e_max (inner) / e_mean [nm]",
                  "gain e_max (inner) / e_mean"),
             _row("---", "---", "---", "---", "---", "---")]
    for sigma in sizes.noise_sigmas:
        cloud = clean.copy()
        cloud[:, 2] += np.random.default_rng(7).normal(0.0, sigma * 1e-6, len(cloud))
        projected = rake_projected_normal(quadratic_fit_normals(cloud), *cloud[:, :2].T)
        angle = np.arccos(np.clip(np.einsum("ij,ij->i", projected[inner],
                                            exact_normal[inner]), -1, 1))
        runs = []
        for smooth in (None, radius):
            path = generate_toolpath(cloud, spiral=sizes.spiral(None), interp="high-order",
                                     smooth_radius=smooth)
            error = np.abs(path.z - surface.height(path.x, path.y)) * 1e6
            middle = np.hypot(path.x, path.y) < 11.5
            runs.append((error.max(), error[middle].max(), error.mean()))
        (a_max, a_in, a_mean), (b_max, b_in, b_mean) = runs
        lines.append(_row(f"{sigma:g}", f"{np.degrees(angle.mean()):.3e}",
                          f"{0.5 * angle.max() ** 2 * 1e6:.2e}",
                          f"{_fmt(a_max)} ({_fmt(a_in)}) / {_fmt(a_mean)}",
                          f"{_fmt(b_max)} ({_fmt(b_in)}) / {_fmt(b_mean)}",
                          f"{a_max / b_max:.2f}x ({a_in / b_in:.2f}x) / {a_mean / b_mean:.2f}x"))
    return lines + [""]


def rake_surfaces() -> dict:
    """The surfaces of the rake-angle table: smooth ones and ones sloped at the axis."""
    import math

    from ..surfaces.analytic import EvenAsphere, OffAxis, Sphere, TiltedPlane, XYPolynomial

    return {
        "even asphere R -60, k -0.5, A4 1e-6": EvenAsphere(-60.0, -0.5, (1e-6,)),
        "XY polynomial": XYPolynomial({(2, 0): 4e-3, (0, 2): -2e-3, (3, 0): 1e-5,
                                       (1, 2): -2e-5, (2, 2): 1e-7, (4, 0): -3e-7}),
        "off-axis paraboloid R -60, 10 deg at the axis": OffAxis(
            EvenAsphere(-60.0, -1.0), 60.0 * math.tan(math.radians(10.0)), 0.0),
        "off-axis paraboloid R -60, 20 deg at the axis": OffAxis(
            EvenAsphere(-60.0, -1.0), 60.0 * math.tan(math.radians(20.0)), 0.0),
        "spherical segment R -30, 20 deg at the axis": OffAxis(
            Sphere(-30.0), 30.0 * math.sin(math.radians(20.0)), 0.0),
        "tilted plane 10 deg": TiltedPlane(10.0),
    }


def rake_table(sizes: Sizes, echo: Optional[Callable[[str], None]] = None) -> list[str]:
    """Rake angles on surfaces sloped at the axis, default mode, against the global envelope."""
    from ..testing.reference import exact_envelope_height
    from ..types import Tool

    surfaces = rake_surfaces()
    xy, _ = cartesian_disc(12.0, n_points=sizes.rake_points)
    warm = cartesian_disc(3.0, n_points=2e4)[0]
    for rake in (0.0, -25.0):  # the kernels compiled before anything is timed
        generate_toolpath(surfaces["tilted plane 10 deg"].sample(warm), tool=Tool(1.0, rake),
                          spiral=Spiral(r_out=1.0, feed=sizes.feed))
    lines = [f"## Rake angles — {len(xy):,} grid points, surfaces sloped at the axis", "",
             "Default mode (high-order), r_T = 1 mm, the spiral to the covered radius; e_max / "
             "e_mean [nm] over the whole spiral except ρ < 0.05 mm against the global envelope "
             "(`tpkern.testing.reference.exact_envelope_height`: the maximum over the whole "
             "nose arc in the tilted rake plane, on the analytic surface); then the whole "
             "path's time and its ratio to β = 0 on the same cloud.", "",
             _row("surface", *(f"β {r:+g}°" for r in sizes.rakes)),
             _row("---", *("---" for _ in sizes.rakes))]
    if echo:
        for line in lines:
            echo(line)
    for name, surface in surfaces.items():
        points = surface.sample(xy)
        cells, base = {}, None
        for rake in sorted(sizes.rakes, key=lambda r: r != 0):  # beta = 0 first: the base
            t = time.perf_counter()
            path = generate_toolpath(points, tool=Tool(1.0, rake), spiral=sizes.spiral(None))
            seconds = time.perf_counter() - t
            base = seconds if rake == 0 else base
            keep = np.hypot(path.x, path.y) >= 0.05
            exact = exact_envelope_height(surface, np.column_stack([path.x, path.y])[keep],
                                          1.0, rake)
            e = np.abs(path.z[keep] - exact) * 1e6
            ratio = f" ({seconds / base:.2f}×)" if base and rake != 0 else ""
            cells[rake] = f"{e.max():.4f} / {e.mean():.5f}, {seconds:.1f} s{ratio}"
        lines.append(_row(name, *(cells[r] for r in sizes.rakes)))
        if echo:
            echo(lines[-1])
    return lines + [""]


SECTIONS: dict[str, Callable] = {
    "table1": table1, "fig6": figure6, "table2": table2, "figs9_10": figures9_10,
    "table3": table3, "table4": table4, "table5": table5, "noise": noise_table,
    "rake": rake_table,
}
NEEDS_FOLDER = ("fig6", "figs9_10")


def write_report(out_dir, *, quick: bool = False, progress=None) -> Path:
    """Compute every section and write ``out_dir/validation.md`` with its figures."""
    from .. import __version__

    sizes = QUICK if quick else Sizes()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    body = []
    for number, (name, section) in enumerate(SECTIONS.items()):
        t = time.perf_counter()
        body += section(sizes, out_dir) if name in NEEDS_FOLDER else section(sizes)
        body.append(f"<sub>{name}: {time.perf_counter() - t:.0f} s</sub>")
        body.append("")
        if progress:
            progress("report", number + 1, len(SECTIONS))
    head = [f"# tpkern against the seed paper ({'quick sizes' if quick else 'paper sizes'})",
            "", f"Written by `tpkern validate --all{' --quick' if quick else ''}` (tpkern "
            f"{__version__}) in {time.perf_counter() - started:.0f} s. r_T = 1 mm, β = 0, feed "
            f"{sizes.feed} mm/rev, {sizes.angle_step}° steps unless a section says otherwise; "
            "errors |z − exact| in nm. "
            "The paper's numbers are copied from its tables.", ""]
    report = out_dir / "validation.md"
    with atomic_path(report) as tmp:
        tmp.write_text("\n".join(head + body))
    return report

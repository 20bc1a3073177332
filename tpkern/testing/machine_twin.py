"""A machine that does not repeat, for testing corrective loops: what it cuts from a commanded
cloud and what an interferometer then measures.

The part is the commanded surface plus the machine's repeatable error (the same every cut) plus
this cut's own non-repeatable error: a drift over the cut's time (a radial profile, since a
spiral cuts from the rim in), a vibration's ripple (random phases), and a fine roughness. The
measurement sees the part re-fixtured (a random shift and clocking), on its own lattice, with
the instrument's white noise. Everything is seeded: a twin gives the same parts every run.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..surfaces.analytic import Surface
from ..surfaces.sampling import cartesian_disc
from ..types import Cloud


@dataclass
class MachineTwin:
    surface: Surface                 # the nominal, analytic
    aperture: float = 5.0            # mm: the part's radius
    repeatable_nm: float = 60.0      # RMS of the machine's repeatable error
    drift_nm: float = 12.0           # RMS of the drift's radial profile, per cut
    ripple_nm: float = 8.0           # RMS of the vibration's ripple, per cut
    roughness_nm: float = 2.0        # RMS of the fine roughness, per cut
    noise_nm: float = 1.5            # the instrument's white noise, per measurement
    shift_um: float = 20.0           # re-fixturing shift (standard deviation, each axis)
    clocking_deg: float = 0.05       # re-fixturing clocking (standard deviation)
    measure_spacing: float = 0.09    # mm: the instrument's lattice
    seed: int = 0

    def repeatable(self, x, y) -> np.ndarray:
        """The machine's own form error (mm): astigmatism, coma and a 2.5 mm ripple."""
        r = self.aperture
        u, v = x / r, y / r
        shape = (0.8 * (u * u - v * v) + 0.5 * (3 * (u * u + v * v) - 2) * u
                 + 0.35 * np.cos(2 * np.pi * np.hypot(x, y) / 2.5))
        return self.repeatable_nm * 1e-6 * shape / 0.62

    def cut(self, commanded: Cloud, number: int) -> "Part":
        """The part cut number ``number`` from ``commanded`` (heights on the nominal lattice)."""
        rng = np.random.default_rng((self.seed, number))
        grid = commanded.grid
        if grid is None:
            raise ValueError("the commanded cloud must be a height map (its lattice)")
        deviation = commanded.points[:, 2] - self.surface.height(commanded.points[:, 0],
                                                                 commanded.points[:, 1])
        image = np.zeros(grid.shape)
        (x0, y0), (dx, dy) = grid.origin, grid.spacing
        col = np.rint((commanded.points[:, 0] - x0) / dx).astype(int)
        row = np.rint((commanded.points[:, 1] - y0) / dy).astype(int)
        image[row, col] = deviation
        return Part(self, image, (x0, y0, dx, dy), *_own_error(rng))


@dataclass
class Part:
    twin: MachineTwin
    commanded: np.ndarray   # commanded - nominal on the nominal lattice (mm)
    lattice: tuple
    drift: np.ndarray
    waves: list
    fine: np.ndarray

    def nonrepeatable(self, x, y) -> np.ndarray:
        """This cut's own error (mm)."""
        t = self.twin
        rho = np.hypot(x, y) / t.aperture
        # a drift over the cut's time is a function of the radius the spiral is at
        drift = sum(c * np.cos(np.pi * (k + 1) * rho) / (k + 1)
                    for k, c in enumerate(self.drift)) / DRIFT_NORM
        ripple = sum(np.cos(2 * np.pi * (x * np.cos(a) + y * np.sin(a)) / wavelength + phase)
                     for wavelength, phase, a in self.waves) / np.sqrt(len(self.waves) / 2)
        i = np.clip(((y / t.aperture + 1) * 31.5).astype(int), 0, 63)
        j = np.clip(((x / t.aperture + 1) * 31.5).astype(int), 0, 63)
        return 1e-6 * (t.drift_nm * drift + t.ripple_nm * ripple
                       + t.roughness_nm * self.fine[i, j])

    def height(self, x, y) -> np.ndarray:
        """The cut surface (mm): commanded + repeatable + this cut's own error."""
        from scipy.ndimage import map_coordinates

        x0, y0, dx, dy = self.lattice
        commanded = map_coordinates(self.commanded, [(y - y0) / dy, (x - x0) / dx], order=1,
                                    mode="nearest")
        return (self.twin.surface.height(x, y) + commanded + self.twin.repeatable(x, y)
                + self.nonrepeatable(x, y))

    def error(self, xy: np.ndarray) -> np.ndarray:
        """The part's true error at nominal points (mm): what a perfect measurement sees."""
        x, y = xy[:, 0], xy[:, 1]
        return self.height(x, y) - self.twin.surface.height(x, y)

    def measure(self, number: int) -> np.ndarray:
        """A measurement (N, 3): the part re-fixtured (shifted, clocked), sampled on the
        instrument's lattice, with its noise."""
        t = self.twin
        rng = np.random.default_rng((t.seed, 1000 + number, int(self.drift[0] * 1e6) % 9973))
        shift = rng.normal(0.0, t.shift_um * 1e-3, 2)
        clocking = np.radians(rng.normal(0.0, t.clocking_deg))
        xy, _ = cartesian_disc(t.aperture + 0.3, spacing=t.measure_spacing)
        c, s = np.cos(clocking), np.sin(clocking)
        # the instrument's point q sees the part point p with q = R p + shift
        p = (xy - shift) @ np.array([[c, -s], [s, c]])
        z = self.height(p[:, 0], p[:, 1]) + rng.normal(0.0, t.noise_nm * 1e-6, len(xy))
        return np.column_stack([xy, z])


RIPPLE_WAVES = 12  # the vibration's plane waves a cut: its RMS varies little from cut to cut
DRIFT_MODES = 8    # the drift's radial modes (amplitudes falling as 1 / k)
DRIFT_NORM = float(np.sqrt(0.5 * sum(1.0 / k ** 2 for k in range(1, DRIFT_MODES + 1))))


def _own_error(rng) -> tuple:
    """A cut's own error: drift coefficients, the ripple's waves, the roughness field."""
    drift = rng.normal(0.0, 1.0, DRIFT_MODES)
    waves = [(rng.uniform(1.5, 3.5), rng.uniform(0, 2 * np.pi), rng.uniform(0, np.pi))
             for _ in range(RIPPLE_WAVES)]
    return drift, waves, rng.standard_normal((64, 64))


def floor_rms_nm(twin: MachineTwin, xy: np.ndarray, cuts: int = 24) -> float:
    """The non-repeatable floor: the RMS, registered (:func:`registered_rms`), of a cut's own
    error over ``xy``, averaged in power over ``cuts`` cuts. What a perfect correction
    leaves."""
    powers = []
    for number in range(cuts):
        rng = np.random.default_rng((twin.seed, 5000 + number))
        part = Part(twin, np.zeros((1, 1)), (0.0, 0.0, 1.0, 1.0), *_own_error(rng))
        powers.append(registered_rms(part.nonrepeatable(xy[:, 0], xy[:, 1]), xy,
                                     twin.surface) ** 2)
    return float(np.sqrt(np.mean(powers)) * 1e6)


def registered(values: np.ndarray, xy: np.ndarray, surface) -> np.ndarray:
    """An error (mm, its finite values) once a registration has taken what a rigid motion of
    the part can make of it (piston, tilts, shifts along the surface's slope, clocking): what
    any interferometer's report of the part shows, and so what a loop can be judged by."""
    ok = np.isfinite(values)
    x, y = xy[ok, 0], xy[ok, 1]
    gx, gy = surface.gradient(x, y)
    basis = np.column_stack([np.ones(ok.sum()), x, y, gx, gy, x * gy - y * gx])
    coef = np.linalg.lstsq(basis, values[ok], rcond=None)[0]
    return values[ok] - basis @ coef


def registered_rms(values: np.ndarray, xy: np.ndarray, surface) -> float:
    """RMS (mm) of :func:`registered`."""
    return float(np.sqrt(np.mean(registered(values, xy, surface) ** 2)))


def loop_on_twin(twin, nominal, xy, area, measurements, passes=3, adaptive=True,
                 repeatability_nm=None, final_parts=6):
    """Cut, measure, correct ``passes`` times; then cut ``final_parts`` with the last program.
    Returns the registered residual RMS (nm) of every pass's parts over that of their own
    non-repeatable error (their floor: what a perfect correction would have left them), and
    the PV of each part (nm)."""
    from ..correction.loop_step import LoopMemory, loop_step

    correction = np.zeros(len(xy))
    memory = LoopMemory()
    cut, rms, pv = 0, [], []
    for k in range(passes + 1):
        commanded = Cloud(nominal.points.copy(), kind="grid", grid=nominal.grid)
        commanded.points[:, 2] -= correction
        parts = [twin.cut(commanded, cut + i)
                 for i in range(measurements if k < passes else final_parts)]
        cut += len(parts)
        errors = [p.error(xy)[area] for p in parts]
        own = [p.nonrepeatable(xy[area, 0], xy[area, 1]) for p in parts]
        rms.append(float(np.sqrt(np.mean([registered_rms(e, xy[area], twin.surface) ** 2
                                           for e in errors]) / np.mean(
            [registered_rms(e, xy[area], twin.surface) ** 2 for e in own]))))
        pv.append([float(np.ptp(registered(e, xy[area], twin.surface)) * 1e6)
                   for e in errors])
        if k == passes:
            break
        step = loop_step(nominal, [p.measure(i) for i, p in enumerate(parts)], correction,
                         memory, repeatability_nm=repeatability_nm, adaptive=adaptive)
        correction, memory = step.correction, step.memory
    return np.array(rms), pv

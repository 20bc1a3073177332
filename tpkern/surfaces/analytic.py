"""Analytic surfaces z = f(x, y) with exact height and exact normal.

They are the references every numeric step is tested against, and the source of built-in
example clouds. Heights in mm; normals are unit vectors (-f_x, -f_y, 1) / norm, n_z > 0.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np


class Surface:
    """A height field with its gradient."""

    name = "surface"

    def height(self, x, y):
        raise NotImplementedError

    def gradient(self, x, y):
        """(f_x, f_y) at (x, y)."""
        raise NotImplementedError

    def normal(self, x, y) -> np.ndarray:
        """Unit normals, shape (..., 3), oriented n_z > 0."""
        fx, fy = self.gradient(np.asarray(x, float), np.asarray(y, float))
        n = np.stack([-fx, -fy, np.ones_like(fx)], axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    def sample(self, xy: np.ndarray) -> np.ndarray:
        """Points (N, 3) on the surface above the XY positions (N, 2)."""
        return np.column_stack([xy[:, 0], xy[:, 1], self.height(xy[:, 0], xy[:, 1])])


@dataclass(frozen=True)
class TiltedPlane(Surface):
    """The seed's z0: z = tan(alpha) * x, alpha in degrees."""

    alpha: float = 5.0
    name = "z0"

    @property
    def slope(self) -> float:
        return math.tan(math.radians(self.alpha))

    def height(self, x, y):
        return self.slope * np.asarray(x, float) + 0.0 * np.asarray(y, float)

    def gradient(self, x, y):
        x = np.asarray(x, float)
        return np.full_like(x, self.slope), np.zeros_like(x)


@dataclass(frozen=True)
class CosineSurface(Surface):
    """The seed's z1: z = b cos(pi x / 8) cos(pi y / 8)."""

    b: float = 3.0
    name = "z1"
    wavenumber = math.pi / 8.0

    def height(self, x, y):
        k = self.wavenumber
        return self.b * np.cos(k * np.asarray(x, float)) * np.cos(k * np.asarray(y, float))

    def gradient(self, x, y):
        k = self.wavenumber
        x = np.asarray(x, float)
        y = np.asarray(y, float)
        return (-self.b * k * np.sin(k * x) * np.cos(k * y),
                -self.b * k * np.cos(k * x) * np.sin(k * y))


@dataclass(frozen=True)
class EvenAsphere(Surface):
    """Even asphere sag z = c r^2 / (1 + sqrt(1 - (1 + kappa) c^2 r^2)) + sum A_2i r^2i.

    ``radius`` is the vertex radius of curvature R = 1 / c in mm: R > 0 is concave (the center
    of curvature on the +Z side, towards the tool), R < 0 convex. ``conic`` is kappa;
    ``coefficients`` are A4, A6, ..., A12 (mm^(1-2i)).
    """

    radius: float = 50.0
    conic: float = 0.0
    coefficients: tuple = field(default_factory=tuple)
    name = "asphere"

    def __post_init__(self):
        if self.radius == 0:
            raise ValueError("radius of curvature must be non-zero (use a large value for a flat)")
        if len(self.coefficients) > 5:
            raise ValueError("at most five coefficients A4 ... A12")

    def _conic_root(self, r2):
        c = 1.0 / self.radius
        arg = 1.0 - (1.0 + self.conic) * c * c * r2
        if np.any(arg < 0):
            raise ValueError("the aperture reaches beyond the asphere's conic section")
        return np.sqrt(arg)

    def height(self, x, y):
        r2 = np.asarray(x, float) ** 2 + np.asarray(y, float) ** 2
        c = 1.0 / self.radius
        z = c * r2 / (1.0 + self._conic_root(r2))
        for i, a in enumerate(self.coefficients, start=2):
            z = z + a * r2 ** i
        return z

    def gradient(self, x, y):
        x = np.asarray(x, float)
        y = np.asarray(y, float)
        r2 = x * x + y * y
        c = 1.0 / self.radius
        # d(sag)/d(r^2) of the conic part is c / (2 sqrt(1 - (1 + k) c^2 r^2))
        dz_dr2 = c / (2.0 * self._conic_root(r2))
        for i, a in enumerate(self.coefficients, start=2):
            dz_dr2 = dz_dr2 + i * a * r2 ** (i - 1)
        return 2.0 * x * dz_dr2, 2.0 * y * dz_dr2


def Sphere(radius: float) -> EvenAsphere:
    """A sphere of radius R (mm): R > 0 concave, R < 0 convex."""
    return EvenAsphere(radius=radius)


@dataclass(frozen=True)
class XYPolynomial(Surface):
    """z = sum c_ij x^i y^j; ``coefficients`` maps (i, j) to c_ij (mm^(1-i-j))."""

    coefficients: dict = field(default_factory=lambda: {(2, 0): 1e-3, (0, 2): -1e-3})
    name = "xypoly"

    def height(self, x, y):
        x = np.asarray(x, float)
        y = np.asarray(y, float)
        z = np.zeros(np.broadcast(x, y).shape)
        for (i, j), c in self.coefficients.items():
            z = z + c * x ** i * y ** j
        return z

    def gradient(self, x, y):
        x = np.asarray(x, float)
        y = np.asarray(y, float)
        fx = np.zeros(np.broadcast(x, y).shape)
        fy = np.zeros_like(fx)
        for (i, j), c in self.coefficients.items():
            if i:
                fx = fx + c * i * x ** (i - 1) * y ** j
            if j:
                fy = fy + c * j * x ** i * y ** (j - 1)
        return fx, fy


def rake_projected_normal(normal: np.ndarray, x, y, rake_angle: float = 0.0) -> np.ndarray:
    """Unit normals projected onto the rake-face plane of the spindle angle C = -theta.

    NumPy form of method step 4 (theta = 0 on the spindle axis), used to build exact references.
    """
    theta = np.where((np.asarray(x) == 0) & (np.asarray(y) == 0), 0.0, np.arctan2(y, x))
    beta = math.radians(rake_angle)
    c = -theta
    n_t = np.stack([-math.cos(beta) * np.sin(c), -math.cos(beta) * np.cos(c),
                    np.full_like(c, math.sin(beta))], axis=-1)
    n_hat = normal - np.sum(normal * n_t, axis=-1, keepdims=True) * n_t
    return n_hat / np.linalg.norm(n_hat, axis=-1, keepdims=True)


def zernike_index(j: int, ordering: str) -> tuple[int, int]:
    """(n, m) of Zernike term j (1-based): m > 0 cos(m theta), m < 0 sin(|m| theta).

    "fringe" (University of Arizona / Fringe: by (n + |m|) / 2, then |m| falling, cos before
    sin: Z4 = 2 rho^2 - 1 focus, Z9 = 6 rho^4 - 6 rho^2 + 1 spherical) or "noll" (the
    Standard ordering, Noll 1976: by n, then |m| rising; even j cos, odd j sin)."""
    if j < 1:
        raise ValueError(f"Zernike index must be >= 1, got {j}")
    if ordering == "fringe":
        k = 0
        d = 0
        while True:
            for am in range(d, -1, -1):
                n = 2 * d - am
                for m in ((am, -am) if am else (0,)):
                    k += 1
                    if k == j:
                        return n, m
            d += 1
    if ordering == "noll":
        n = 0
        while (n + 1) * (n + 2) // 2 < j:
            n += 1
        first = n * (n + 1) // 2 + 1
        slots = []
        for am in range(n % 2, n + 1, 2):
            slots += [am] if am == 0 else [am, am]
        am = slots[j - first]
        return n, (0 if am == 0 else (am if j % 2 == 0 else -am))
    raise ValueError(f"Zernike ordering must be 'fringe' or 'noll', got {ordering!r}")


def _zernike_terms(n: int, m: int, normalised: bool):
    """Z_n^m as sum_k a_k (rho^2)^p_k Re/Im((u + i v)^|m|): a polynomial in u, v (exact at
    the centre, where the polar form's derivatives are singular)."""
    am = abs(m)
    terms = []
    for k in range((n - am) // 2 + 1):
        a = ((-1) ** k * math.factorial(n - k)
             / (math.factorial(k) * math.factorial((n + am) // 2 - k)
                * math.factorial((n - am) // 2 - k)))
        terms.append((a, (n - am) // 2 - k))
    scale = math.sqrt(2 * (n + 1) / (1 + (m == 0))) if normalised else 1.0
    return [(scale * a, p) for a, p in terms], am, m < 0


def zernike_value_and_gradient(n: int, m: int, u, v, normalised: bool):
    """Z_n^m at (u, v) (unit-disc coordinates) and its u and v derivatives."""
    terms, am, use_sin = _zernike_terms(n, m, normalised)
    w = u + 1j * v
    r2 = u * u + v * v
    power = w ** am
    dpower = am * w ** (am - 1) if am else np.zeros_like(w)
    angular = power.imag if use_sin else power.real
    d_ang_du = (dpower.imag if use_sin else dpower.real)
    d_ang_dv = ((1j * dpower).imag if use_sin else (1j * dpower).real)
    radial = np.zeros_like(r2)
    d_radial = np.zeros_like(r2)   # d radial / d(r2)
    for a, p in terms:
        radial = radial + a * r2 ** p
        if p:
            d_radial = d_radial + a * p * r2 ** (p - 1)
    value = radial * angular
    du = 2 * u * d_radial * angular + radial * d_ang_du
    dv = 2 * v * d_radial * angular + radial * d_ang_dv
    return value, du, dv


@dataclass(frozen=True)
class ZernikeSurface(Surface):
    """A base conic plus Zernike terms, as optical design programs define most freeforms:
    z = conic(radius, conic)(x, y) + sum_j c_j Z_j(x / R_n, y / R_n).

    ``coefficients`` maps the index j to c_j (mm) in ``ordering`` "fringe" (unnormalised,
    peak 1) or "noll" (the Standard ordering, RMS-normalised: sqrt(2 (n + 1) / (1 + d_m0)));
    ``norm_radius`` R_n is the normalisation radius, mm. ``radius`` None: no base (a flat).
    """

    coefficients: dict = field(default_factory=dict)
    norm_radius: float = 10.0
    ordering: str = "fringe"
    radius: Optional[float] = None
    conic: float = 0.0
    name = "zernike"

    def __post_init__(self):
        if not self.norm_radius > 0:
            raise ValueError(f"normalisation radius must be > 0 mm, got {self.norm_radius}")
        if self.ordering not in ("fringe", "noll"):
            raise ValueError(f"Zernike ordering must be 'fringe' or 'noll', got "
                             f"{self.ordering!r}")
        for j in self.coefficients:
            zernike_index(int(j), self.ordering)

    def _terms(self, x, y):
        u = np.asarray(x, float) / self.norm_radius
        v = np.asarray(y, float) / self.norm_radius
        z = np.zeros(np.broadcast(u, v).shape)
        du, dv = np.zeros_like(z), np.zeros_like(z)
        for j, c in self.coefficients.items():
            n, m = zernike_index(int(j), self.ordering)
            value, gu, gv = zernike_value_and_gradient(n, m, u, v, self.ordering == "noll")
            z, du, dv = z + c * value, du + c * gu, dv + c * gv
        return z, du / self.norm_radius, dv / self.norm_radius

    def height(self, x, y):
        z, _, _ = self._terms(x, y)
        if self.radius is not None:
            z = z + EvenAsphere(self.radius, self.conic).height(x, y)
        return z

    def gradient(self, x, y):
        _, fx, fy = self._terms(x, y)
        if self.radius is not None:
            bx, by = EvenAsphere(self.radius, self.conic).gradient(x, y)
            fx, fy = fx + bx, fy + by
        return fx, fy


SURFACES = {"z0": TiltedPlane, "z1": CosineSurface, "sphere": Sphere, "asphere": EvenAsphere,
            "xypoly": XYPolynomial, "zernike": ZernikeSurface}


@dataclass(frozen=True)
class OffAxis(Surface):
    """An off-axis section of a parent surface: z(x, y) = parent(x + dx, y + dy) - parent(dx, dy),
    the part's own axis at the parent's point (dx, dy) (off-axis parabolas, segments)."""

    parent: Surface = field(default_factory=lambda: EvenAsphere(radius=-200.0, conic=-1.0))
    dx: float = 30.0
    dy: float = 0.0
    name = "off-axis"

    def height(self, x, y):
        return (self.parent.height(np.asarray(x, float) + self.dx, np.asarray(y, float) + self.dy)
                - self.parent.height(self.dx, self.dy))

    def gradient(self, x, y):
        return self.parent.gradient(np.asarray(x, float) + self.dx, np.asarray(y, float) + self.dy)


# -- non-smooth surfaces: slope kinks and steps, where the offsets of two flanks cross -----
def lattice_centres(x, y, pitch: float, lattice: str):
    """The lattice point nearest to each (x, y): a square lattice of ``pitch``, or a hexagonal
    one (rows ``pitch`` apart along x, offset by half a pitch every sqrt(3)/2 pitch in y)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if lattice == "square":
        return pitch * np.round(x / pitch), pitch * np.round(y / pitch)
    if lattice != "hexagonal":
        raise ValueError(f"lattice must be square or hexagonal, got {lattice!r}")
    row = math.sqrt(3.0) / 2.0 * pitch
    best_x, best_y, best_d = None, None, None
    base = np.floor(y / row)
    for dj in (0.0, 1.0):  # the two rows around y, each with its nearest column
        j = base + dj
        shift = 0.5 * pitch * (np.mod(j, 2.0))
        cx = pitch * np.round((x - shift) / pitch) + shift
        cy = j * row
        d = (x - cx) ** 2 + (y - cy) ** 2
        if best_d is None:
            best_x, best_y, best_d = cx, cy, d
        else:
            closer = d < best_d
            best_x = np.where(closer, cx, best_x)
            best_y = np.where(closer, cy, best_y)
            best_d = np.where(closer, d, best_d)
    return best_x, best_y


@dataclass(frozen=True)
class LensletArray(Surface):
    """A microlens array: spherical caps of radius ``radius`` on a square or hexagonal
    lattice of ``pitch`` (mm), each cell the part of the plane nearest its lattice point.
    Convex lenslets (``convex=True``) meet in concave valleys, concave ones in convex ridges:
    a slope kink along every cell boundary. Heights are 0 at each lenslet's centre."""

    pitch: float = 1.0
    radius: float = 2.0
    lattice: str = "square"
    convex: bool = True
    name = "lenslets"

    def _local(self, x, y):
        cx, cy = lattice_centres(x, y, self.pitch, self.lattice)
        return np.asarray(x, float) - cx, np.asarray(y, float) - cy

    def height(self, x, y):
        u, v = self._local(x, y)
        sag = self.radius - np.sqrt(self.radius ** 2 - u * u - v * v)
        return -sag if self.convex else sag

    def kink_distance(self, x, y):
        """Distance to the nearest cell boundary (mm): to the bisector with each neighbouring
        lattice point, (|x - c_k|^2 - |x - c|^2) / 2 |c_k - c|, the least."""
        u, v = self._local(x, y)
        p = self.pitch
        if self.lattice == "square":
            steps = [(p, 0.0), (-p, 0.0), (0.0, p), (0.0, -p)]
        else:
            steps = [(p * np.cos(a), p * np.sin(a)) for a in np.arange(6) * np.pi / 3]
        return np.min([((u - a) ** 2 + (v - b) ** 2 - u * u - v * v) / (2 * p)
                       for a, b in steps], axis=0)

    def gradient(self, x, y):
        u, v = self._local(x, y)
        root = np.sqrt(self.radius ** 2 - u * u - v * v)
        sign = -1.0 if self.convex else 1.0
        return sign * u / root, sign * v / root


@dataclass(frozen=True)
class StepSurface(Surface):
    """A plane with a straight step of ``height`` (mm) where x crosses ``at``, on a gentle
    tilt ``slope`` in y (a diffractive or segmented part's step)."""

    height_mm: float = 1e-3
    at: float = 0.3
    slope: float = 0.01
    name = "step"

    def height(self, x, y):
        x, y = np.asarray(x, float), np.asarray(y, float)
        return self.slope * y + np.where(x >= self.at, self.height_mm, 0.0)

    def gradient(self, x, y):
        x = np.asarray(x, float)
        return np.zeros_like(x), np.full_like(x, self.slope)

    def kink_distance(self, x, y):
        return np.abs(np.asarray(x, float) - self.at)


@dataclass(frozen=True)
class KinkedSurface(Surface):
    """Two sloped segments meeting along x = ``at``: slopes ``left`` and ``right`` in x (a
    concave kink where right > left), plus a gentle quadratic in y."""

    left: float = -0.05
    right: float = 0.08
    at: float = 0.2
    curvature: float = 0.01
    name = "kink"

    def height(self, x, y):
        x, y = np.asarray(x, float), np.asarray(y, float)
        d = x - self.at
        return np.where(d < 0, self.left, self.right) * d + 0.5 * self.curvature * y * y

    def gradient(self, x, y):
        x, y = np.asarray(x, float), np.asarray(y, float)
        return np.where(x < self.at, self.left, self.right), self.curvature * y

    def kink_distance(self, x, y):
        return np.abs(np.asarray(x, float) - self.at)


@dataclass(frozen=True)
class DefectSurface(Surface):
    """A smooth base surface with a dig (a pit) and a particle (a bump), each a paraboloid
    cap of the given depth/height over a disc of the given radius (mm): a slope kink along
    each rim. The dig's rim is a ridge, the particle's a valley. A feature must span a few
    point spacings to be seen at all: a sampled cloud says nothing of what lies between its
    points (the defaults span ~5 at the seed's 1E6-point spacing)."""

    base: Optional[Surface] = None
    dig_at: tuple = (1.0, 0.5)
    dig_depth: float = 2e-3
    dig_radius: float = 0.1
    particle_at: tuple = (-1.5, -0.8)
    particle_height: float = 1e-3
    particle_radius: float = 0.1
    name = "defects"

    def _features(self):
        return ((self.dig_at, -self.dig_depth, self.dig_radius),
                (self.particle_at, self.particle_height, self.particle_radius))

    def height(self, x, y):
        base = self.base or CosineSurface(0.1)
        x, y = np.asarray(x, float), np.asarray(y, float)
        z = base.height(x, y)
        for at, amount, radius in self._features():
            d2 = ((x - at[0]) ** 2 + (y - at[1]) ** 2) / radius ** 2
            z = z + amount * np.clip(1.0 - d2, 0.0, None)
        return z

    def gradient(self, x, y):
        base = self.base or CosineSurface(0.1)
        fx, fy = base.gradient(x, y)
        x, y = np.asarray(x, float), np.asarray(y, float)
        for at, amount, radius in self._features():
            dx, dy = x - at[0], y - at[1]
            inside = dx * dx + dy * dy < radius * radius
            scale = np.where(inside, -2.0 * amount / radius ** 2, 0.0)
            fx, fy = fx + scale * dx, fy + scale * dy
        return fx, fy

    def kink_distance(self, x, y):
        """Distance to the nearer rim (mm)."""
        x, y = np.asarray(x, float), np.asarray(y, float)
        return np.min([np.abs(np.hypot(x - at[0], y - at[1]) - radius)
                       for at, _, radius in self._features()], axis=0)


def inverse_offset_height(surface, xy: np.ndarray, tool_radius: float = 1.0,
                          steps: int = 60) -> np.ndarray:
    """Height at ``xy`` (M, 2) of the surface :func:`inverse_offset` samples, mm: the center
    position v_xy with v_xy - r_T n_tilde_xy(v) = xy by fixed-point steps (they contract by
    ~r_T times the curvature), then v_z - r_T n_tilde_z."""
    xy = np.asarray(xy, dtype=np.float64)
    v = xy.copy()
    for _ in range(steps):
        n_tilde = rake_projected_normal(surface.normal(v[:, 0], v[:, 1]), v[:, 0], v[:, 1])
        v = xy + tool_radius * n_tilde[:, :2]
    return surface.height(v[:, 0], v[:, 1]) - tool_radius * n_tilde[:, 2]


def inverse_offset(surface, xy: np.ndarray, tool_radius: float = 1.0) -> np.ndarray:
    """The surface a tool of radius r_T cuts when its center runs on ``surface`` at ``xy``:
    w = v - r_T n_tilde(v), n_tilde the exact normal projected on the rake plane (rake 0)."""
    n_tilde = rake_projected_normal(surface.normal(xy[:, 0], xy[:, 1]), xy[:, 0], xy[:, 1])
    return surface.sample(xy) - tool_radius * n_tilde

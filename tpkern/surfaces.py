"""Analytic surfaces z = f(x, y) with exact height and exact normal.

They are the references every numeric step is tested against, and the source of built-in
example clouds. Heights in mm; normals are unit vectors (-f_x, -f_y, 1) / norm, n_z > 0.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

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


SURFACES = {"z0": TiltedPlane, "z1": CosineSurface, "sphere": Sphere, "asphere": EvenAsphere,
            "xypoly": XYPolynomial}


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

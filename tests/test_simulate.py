"""Cutting simulation against closed forms: scallops on a flat, a sphere within the scallop."""
import numpy as np
import pytest

import tpkern
from tpkern.correction.simulate import scallop_height, simulate_cut


def test_flat_cut_has_the_theoretical_scallop(arch):
    g = np.linspace(-1.2, 1.2, 61)
    x, y = [a.ravel() for a in np.meshgrid(g, g)]
    feed, radius = 0.05, 0.5
    path = tpkern.generate_toolpath(np.column_stack([x, y, np.zeros_like(x)]),
                                    tool=tpkern.Tool(radius=radius),
                                    spiral=tpkern.Spiral(r_out=1.0, feed=feed, angle_step=0.5))
    rho = np.linspace(0.3, 0.8, 2001)
    cut = simulate_cut(path, np.column_stack([rho, np.zeros_like(rho)]))
    scallop = scallop_height(feed, radius)
    assert scallop == pytest.approx(feed ** 2 / (8 * radius), rel=1e-3)
    assert cut.min() == pytest.approx(0.0, abs=1e-12)
    assert cut.max() == pytest.approx(scallop, rel=1e-3)


def test_sphere_cut_matches_within_the_scallop(arch):
    sphere = tpkern.surfaces.analytic.Sphere(30.0)
    xy, _ = tpkern.surfaces.sampling.cartesian_disc(4.0, spacing=0.01)
    feed, radius = 0.02, 0.5
    path = tpkern.generate_toolpath(sphere.sample(xy), tool=tpkern.Tool(radius=radius),
                                    spiral=tpkern.Spiral(r_out=3.0, feed=feed, angle_step=1.0))
    rng = np.random.default_rng(1)
    r = np.sqrt(rng.uniform(0.25, 2.5 ** 2, 3000))
    t = rng.uniform(0, 2 * np.pi, 3000)
    probe = np.column_stack([r * np.cos(t), r * np.sin(t)])
    error = simulate_cut(path, probe) - sphere.height(probe[:, 0], probe[:, 1])
    # the nose leaves material only: 0 <= error <= the scallop of a concave R = 30 mm face at
    # its steepest here (+ 1 nm for the path's own error)
    slope = np.degrees(np.arcsin(2.5 / 30.0))
    bound = scallop_height(feed, radius, surface_radius=30.0, slope_deg=slope)
    assert error.min() > -1e-6
    assert error.max() < bound + 1e-6
    assert error.max() > 0.9 * scallop_height(feed, radius)  # the marks are really there

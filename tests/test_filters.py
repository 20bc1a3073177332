"""Areal Gaussian and robust Gaussian regression filters against closed forms."""
import numpy as np
import pytest

from tpkern.correction.filters import gaussian_filter, robust_gaussian_filter


def sine_map(wavelength, n=400, h=0.01, amplitude=1.0):
    x = np.arange(n) * h
    gx, gy = np.meshgrid(x, x)
    return amplitude * np.sin(2 * np.pi * gx / wavelength), h


def test_sine_at_the_cutoff_keeps_half_its_amplitude():
    z, h = sine_map(0.8)
    mean = gaussian_filter(z, h, cutoff=0.8)
    core = mean[150:250, 150:250]  # away from the edges
    amplitude = (core.max() - core.min()) / 2
    assert amplitude == pytest.approx(0.5, abs=0.01)


def test_long_waves_pass_and_short_waves_stop():
    z, h = sine_map(8.0)
    assert np.abs(gaussian_filter(z, h, 0.8) - z)[150:250, 150:250].max() < 0.02
    z, h = sine_map(0.08)
    # exp(-69) in theory; the kernel truncated at 4 sigma leaves ~1e-6
    assert np.abs(gaussian_filter(z, h, 0.8))[150:250, 150:250].max() < 1e-5


def test_second_order_follows_a_paraboloid_to_the_edge():
    x = (np.arange(201) - 100) * 0.01
    gx, gy = np.meshgrid(x, x)
    z = 0.3 * gx ** 2 - 0.2 * gx * gy + 0.1 * gy ** 2
    assert np.abs(gaussian_filter(z, 0.01, 0.5, order=2) - z).max() < 1e-9
    assert np.abs(gaussian_filter(z, 0.01, 0.5, order=0) - z).max() > 1e-3  # order 0 is biased


def test_dropouts_stay_or_are_filled():
    z, h = sine_map(4.0, n=200)
    z[90:110, 90:110] = np.nan
    kept = gaussian_filter(z, h, 0.8)
    filled = gaussian_filter(z, h, 0.8, fill=True)
    assert np.isnan(kept[100, 100]) and np.isfinite(filled).all()
    exact = np.sin(2 * np.pi * np.arange(200) * h / 4.0)[100]
    assert filled[100, 100] == pytest.approx(exact * np.exp(-np.pi * (0.4697 * 0.8 / 4) ** 2),
                                             abs=0.02)


@pytest.mark.parametrize("order", [0, 2])
def test_robust_filter_ignores_outliers(order, rng):
    z, h = sine_map(1.0, n=200, amplitude=1.0)
    clean, _ = robust_gaussian_filter(z, h, 0.25, order=order)
    spoiled = z.copy()
    hit = rng.random(z.shape) < 0.01
    spoiled[hit] += 100.0 * rng.choice([-1.0, 1.0], hit.sum())
    robust, report = robust_gaussian_filter(spoiled, h, 0.25, order=order)
    # 1 % outliers of 100x the signal move the robust result by < 1 % of the signal
    assert np.abs(robust - clean).max() < 0.01
    assert report["outlier_fraction"] >= 0.009
    plain = gaussian_filter(spoiled, h, 0.25, order=order)
    assert np.abs(plain - gaussian_filter(z, h, 0.25, order=order)).max() > 0.5  # the plain one

"""The measured tool edge: the arc fit of noisy edge points, the radius error delta(phi) as
a smooth function, and its files."""
import numpy as np
import pytest

from tpkern.errors import CloudFormatError, ToolpathParameterError
from tpkern.tool.edge import ToolEdge, fit_arc, read_edge

R = 0.5                  # mm
HALF = np.radians(50.0)  # half the included angle of 100 deg


def edge_points(rng, delta=lambda phi: 0.0 * phi, noise_nm=5.0, n=3000, centre=(0.2, 1.3),
                outliers=0):
    phi = np.sort(rng.uniform(-HALF, HALF, n))
    r = R + delta(phi) + rng.normal(0.0, noise_nm * 1e-6, n)
    points = np.column_stack([centre[0] + r * np.sin(phi), centre[1] - r * np.cos(phi)])
    if outliers:  # dust: half a micrometre off the edge, either way
        bad = rng.choice(n, outliers, replace=False)
        radial = np.column_stack([np.sin(phi[bad]), -np.cos(phi[bad])])
        points[bad] += rng.choice([-1, 1], (outliers, 1)) * 500e-6 * radial
    return phi, points


def test_the_arc_fit_recovers_radius_and_centre_to_1_nm(rng):
    """10,000 points over +-50 deg with 3 nm noise and 1 % dust half a micrometre off: radius
    and centre within 1 nm of the truth, the dust left out, the RMS the noise's."""
    _, points = edge_points(rng, noise_nm=3.0, n=10_000, outliers=100)
    fit = fit_arc(points)
    assert abs(fit.radius - R) < 1e-6
    assert np.abs(fit.centre - (0.2, 1.3)).max() < 1e-6
    assert (~fit.kept).sum() >= 100 and fit.kept.sum() > 9850
    assert 2.5e-6 < fit.rms < 3.5e-6


def test_the_arc_fit_is_exact_without_noise():
    phi = np.linspace(-HALF, HALF, 7)
    points = np.column_stack([-3.0 + 2.0 * np.sin(phi), 4.0 - 2.0 * np.cos(phi)])
    fit = fit_arc(points)
    assert abs(fit.radius - 2.0) < 1e-12 and np.abs(fit.centre - (-3.0, 4.0)).max() < 1e-12


def test_delta_is_the_waviness_of_the_issue(rng):
    """delta(phi) = 40 nm cos(3 phi) + 20 nm phi / phi_max from samples with 1 nm noise: the
    smoothing spline returns it within 1 nm over the edge; NaN beyond the measured span."""
    def truth(phi):
        return (40.0 * np.cos(3 * phi) + 20.0 * phi / HALF) * 1e-6

    phi = np.linspace(-HALF, HALF, 400)
    edge = ToolEdge.from_samples(R, 100.0, phi, truth(phi) + rng.normal(0, 1e-6, phi.size))
    probe = np.linspace(-HALF, HALF, 97)
    assert np.abs(edge.delta(probe) - truth(probe)).max() < 1e-6
    assert np.isnan(edge.delta(HALF + 0.01)) and edge.half_angle == pytest.approx(HALF)
    assert edge.radius_at(0.0) == pytest.approx(R + 40e-6, abs=1e-6)


def test_points_of_a_wavy_edge_give_its_waviness(rng):
    """From measured points of a wavy edge the nominal radius is the fitted arc's, and delta
    what the points leave about it: with 2 nm noise, within 1 nm (radius) and 1.5 nm (delta)
    of the same fit to the same edge without noise (a circle through a wavy edge takes part
    of the waviness into its three parameters, the same part both times)."""
    phi = np.sort(rng.uniform(-HALF, HALF, 3000))
    wave = 40e-6 * np.cos(3 * phi)

    def points(noise):
        r = R + wave + noise
        return np.column_stack([0.2 + r * np.sin(phi), 1.3 - r * np.cos(phi)])

    edge, fit = ToolEdge.from_points(points(rng.normal(0.0, 2e-6, phi.size)), 100.0)
    exact, exact_fit = ToolEdge.from_points(points(0.0), 100.0)
    probe = np.linspace(-0.8 * HALF, 0.8 * HALF, 41)
    assert abs(fit.radius - exact_fit.radius) < 1e-6
    assert np.abs(edge.delta(probe) - exact.delta(probe)).max() < 1.5e-6
    assert np.ptp(exact.delta(probe)) > 5e-6  # what the circle leaves of the wave: ~10 nm


def test_edge_files_of_both_kinds(tmp_path, rng):
    phi = np.linspace(-HALF, HALF, 60)
    angles = tmp_path / "delta.csv"
    angles.write_text("angle_deg,delta_nm\n" + "\n".join(
        f"{np.degrees(p):.6f},{40 * np.cos(3 * p):.6f}" for p in phi))
    edge = read_edge(angles, radius=R)
    assert edge.radius == R and abs(edge.delta(0.0) - 40e-6) < 1e-6
    _, points = edge_points(rng, noise_nm=1.0, n=500)
    xz = tmp_path / "edge.txt"
    xz.write_text("# edge from the tool microscope\nx_mm; z_mm\n" + "\n".join(
        f"{x:.9f}; {z:.9f}" for x, z in points))
    assert abs(read_edge(xz).radius - R) < 1e-6
    bare = tmp_path / "bare.csv"  # no header: points unless a radius is given
    bare.write_text("\n".join(f"{x:.9f} {z:.9f}" for x, z in points))
    assert abs(read_edge(bare).radius - R) < 1e-6


def test_edge_files_as_spreadsheets_write_them(tmp_path):
    """A spreadsheet's export: a byte-order mark, CRLF line ends, no header; and a European
    one: semicolons between fields, a decimal comma."""
    phi = np.linspace(-50.0, 50.0, 41)
    delta = 40 * np.cos(3 * np.radians(phi))
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + "\r\n".join(f"{a:.4f},{d:.4f}" for a, d in
                                                  zip(phi, delta)).encode())
    european = tmp_path / "eu.csv"
    european.write_text("Winkel;Abweichung\n" + "\n".join(
        f"{a:.4f};{d:.4f}".replace(".", ",") for a, d in zip(phi, delta)))
    for path in (bom, european):
        edge = read_edge(path, radius=R)
        assert len(edge.angles) == 41  # the first row is kept, not taken for a header
        assert abs(edge.delta(0.0) - 40e-6) < 1e-7 and abs(edge.angles[0] + HALF) < 1e-9


@pytest.mark.parametrize("text, message", [("angle_deg,delta_nm\n1,2\n3,x\n", "line 3"),
                                           ("", "no rows"), ("1\n", "two columns")])
def test_bad_edge_files_name_the_line(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(CloudFormatError, match=message):
        read_edge(path, radius=R)


def test_an_angle_file_without_a_radius_is_refused(tmp_path):
    path = tmp_path / "delta.csv"
    path.write_text("angle_deg,delta_nm\n" + "\n".join(f"{a},0" for a in range(-50, 51, 5)))
    with pytest.raises(ToolpathParameterError, match="nominal tool radius"):
        read_edge(path)
    with pytest.raises(CloudFormatError, match="no such"):
        read_edge(tmp_path / "missing.csv", radius=R)

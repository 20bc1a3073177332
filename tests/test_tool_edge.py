"""The measured tool edge in the path and in the cut: the first-order lift against the exact
support point, the compensated cut of an asphere and of z1 against the nominal surface, the
refusal of contacts beyond the included angle, and the command line."""
import json

import numpy as np
import pytest
from typer.testing import CliRunner

import tpkern
from tpkern.correction.simulate import ideal_toolpath, simulate_cut
from tpkern.errors import ToolpathParameterError
from tpkern.method.tool_edge import contact_angles, first_order_error
from tpkern.surfaces.analytic import (
    CosineSurface,
    EvenAsphere,
    inverse_offset,
    inverse_offset_height,
)
from tpkern.surfaces.sampling import cartesian_disc
from tpkern.tool.edge import ToolEdge
from tpkern_cli import app

R_T = 0.5
HALF = np.radians(50.0)
NM = 1e-6
ASPHERE = EvenAsphere(radius=-8.0, conic=-0.5)  # convex, 17 deg at the rim of r = 2.5
SPIRAL = tpkern.Spiral(r_out=2.0, feed=0.01, angle_step=1.0)
# radial lines of nodes, off the path's whole-degree points (the cut there is between them)
LINE_ANGLES = np.radians([12.3, 131.7, 253.1])
LINE_RADII = np.arange(0.6, 1.9, 0.0001)  # 100 nodes a feed: the marks' bottoms to 1e-8 nm


def issue_delta(phi):
    """The issue's edge: 40 nm cos(3 phi) + 20 nm phi / phi_max on a 0.5 mm nose."""
    return (40.0 * np.cos(3 * phi) + 20.0 * phi / HALF) * NM


def issue_edge(included_angle=100.0):
    phi = np.linspace(-HALF, HALF, 401)
    return ToolEdge.from_samples(R_T, included_angle, phi, issue_delta(phi))


def support_reach(edge, psi, samples=20001):
    """The exact support function: max over phi of r(phi) cos(phi - psi), by a dense search
    refined by the parabola through the best sample and its neighbours."""
    phi = np.linspace(-HALF, HALF, samples)
    r = edge.radius_at(phi)
    reach = np.empty(len(psi))
    for i, p in enumerate(psi):
        values = r * np.cos(phi - p)
        j = int(np.clip(np.argmax(values), 1, samples - 2))
        a, b, c = values[j - 1:j + 2]
        reach[i] = b + (a - c) ** 2 / (8.0 * (2 * b - a - c))  # the parabola's top
    return reach


def test_the_first_order_lift_is_within_its_bound_of_the_exact_support_point():
    """c = p + (r + delta(phi_c)) n misses the exact support point by delta'^2 / (2 (r + delta
    - delta'')): the exact reach minus the first-order one is that, to 10 %, and below
    0.03 nm for the issue's edge."""
    edge = issue_edge()
    psi = np.radians(np.linspace(-45.0, 45.0, 91))
    missed = support_reach(edge, psi) - edge.radius_at(psi)
    bound = first_order_error(edge, psi)
    assert missed.min() > -1e-15
    assert np.all(np.abs(missed - bound) <= 0.1 * bound + 1e-15)
    assert 0.005 * NM < bound.max() < 0.03 * NM


def bottoms(values):
    """The feed marks' bottoms along a line: the local minima."""
    inner = values[1:-1]
    return inner[(inner <= values[:-2]) & (inner <= values[2:])]


def cut_bottoms(path, surface_height, edge=None):
    """Bottoms of (cut - surface) along the radial lines: where the edge touched; the path
    between its points as the points promise (16 samples a step)."""
    between = ideal_toolpath(path, 16)
    found = []
    for angle in LINE_ANGLES:
        xy = np.column_stack([LINE_RADII * np.cos(angle), LINE_RADII * np.sin(angle)])
        found.append(bottoms(simulate_cut(between, xy, edge) - surface_height(xy)))
    return np.concatenate(found)


@pytest.fixture(scope="module", params=["asphere", "z1"])
def surface_case(request):
    xy, _ = cartesian_disc(2.6, spacing=0.015)
    if request.param == "asphere":
        return ASPHERE.sample(xy), lambda q: ASPHERE.height(q[:, 0], q[:, 1])
    z1 = CosineSurface(1.0)
    return inverse_offset(z1, xy, R_T), lambda q: inverse_offset_height(z1, q, R_T)


def test_the_compensated_path_cuts_the_nominal_surface_with_the_wavy_edge(surface_case):
    """The issue's edge: the compensated path's cut touches the surface within 1 nm (the
    bottoms of its feed marks); the nominal path cut with the same edge is off by the edge's
    form, 12-40 nm here. The round nose's own cut is the check of the check."""
    cloud, height = surface_case
    edge = issue_edge()
    tool = tpkern.Tool(R_T)
    nominal = tpkern.generate_toolpath(cloud, tool=tool, spiral=SPIRAL)
    compensated = tpkern.generate_toolpath(cloud, tool=tool, spiral=SPIRAL, tool_edge=edge)
    round_nose = cut_bottoms(nominal, height)
    uncompensated = cut_bottoms(nominal, height, edge)
    with_edge = cut_bottoms(compensated, height, edge)
    assert np.abs(round_nose).max() < 0.1 * NM
    assert np.abs(with_edge).max() < 1.0 * NM
    assert np.abs(uncompensated).max() > 25 * NM and np.abs(uncompensated).min() > 10 * NM
    lift = compensated.z - nominal.z  # the edge's form where it touches: 12-40 nm
    assert 10 * NM < lift.min() and lift.max() < 41 * NM
    assert compensated.stats.edge["lift_nm"] == pytest.approx([lift.min() / NM,
                                                               lift.max() / NM])


def test_the_lift_is_the_edge_error_over_the_normal(surface_case):
    """Rake 0: dz = delta(phi_c) / n~_z, phi_c the angle of contact minus center."""
    cloud, _ = surface_case
    edge = issue_edge()
    nominal = tpkern.generate_toolpath(cloud, tool=tpkern.Tool(R_T), spiral=SPIRAL)
    compensated = tpkern.generate_toolpath(cloud, tool=tpkern.Tool(R_T), spiral=SPIRAL,
                                           tool_edge=edge)
    phi = contact_angles(nominal)
    n_z = (nominal.z - nominal.cz) / R_T
    expected = issue_delta(phi) / n_z
    assert np.abs(compensated.z - nominal.z - expected).max() < 0.1 * NM  # the spline's fit
    assert np.array_equal(compensated.X, nominal.X) and np.array_equal(compensated.c,
                                                                         nominal.c)


def test_contacts_beyond_the_included_angle_are_refused_with_positions():
    xy, _ = cartesian_disc(2.6, spacing=0.02)
    narrow = issue_edge(included_angle=20.0)  # +-10 deg; the asphere slopes to 15 deg
    with pytest.raises(ToolpathParameterError, match=r"contact angle reaches -1\d\.\d+ deg "
                       r"at [\d,]+ path point.*beyond the tool edge's -10.00 \.\.\. 10.00 "
                       r"deg.*flank would cut.*\(x, y\) mm: \(-?\d"):
        tpkern.generate_toolpath(ASPHERE.sample(xy), tool=tpkern.Tool(R_T), spiral=SPIRAL,
                                 tool_edge=narrow)


def test_an_edge_of_another_radius_is_refused():
    xy, _ = cartesian_disc(2.6, spacing=0.05)
    with pytest.raises(ToolpathParameterError, match="nominal radius 0.500000 mm is not the "
                       "tool's 0.600000"):
        tpkern.generate_toolpath(ASPHERE.sample(xy), tool=tpkern.Tool(0.6), spiral=SPIRAL,
                                 tool_edge=issue_edge())


def test_the_command_line_lifts_the_path_and_cuts_with_the_edge(tmp_path):
    """toolpath --tool-edge and simulate --tool-edge on an angle_deg,delta_nm file: the path
    lifts by the edge's error, the summary says so, and the simulated form error with the
    edge equals the nominal path's with a round nose within 1 nm. A gentle sphere: its
    contacts lie within 0.02 mm of the centers, inside the simulation's 0.98 r_out."""
    xy, _ = cartesian_disc(2.6, spacing=0.02)
    np.save(tmp_path / "asphere.npy", EvenAsphere(radius=-50.0).sample(xy))
    phi = np.linspace(-HALF, HALF, 201)
    rows = "\n".join(f"{np.degrees(p):.6f},{issue_delta(p) / NM:.6f}" for p in phi)
    (tmp_path / "edge.csv").write_text("angle_deg,delta_nm\n" + rows + "\n")
    runner = CliRunner()
    common = ["--tool-radius", "0.5", "--r-out", "2", "--feed", "0.01"]
    plain = runner.invoke(app, ["toolpath", str(tmp_path / "asphere.npy"), "-o",
                                str(tmp_path / "plain.csv"), *common])
    lifted = runner.invoke(app, ["toolpath", str(tmp_path / "asphere.npy"), "-o",
                                 str(tmp_path / "edge.zarr"), *common, "--tool-edge",
                                 str(tmp_path / "edge.csv")])
    assert plain.exit_code == 0 and lifted.exit_code == 0, lifted.output
    assert "tool edge (radius 0.500000 mm): contact angles" in lifted.output
    from tpkern.io.files import read_toolpath

    a, b = read_toolpath(tmp_path / "plain.csv", 0.5, 0.0), read_toolpath(tmp_path / "edge.zarr")
    assert 38 * NM < (b.Z - a.Z).min() and (b.Z - a.Z).max() < 41 * NM

    def simulated(path, *edge):
        done = runner.invoke(app, ["simulate", str(path), "--nominal",
                                   str(tmp_path / "asphere.npy"), "--spacing", "0.1", *edge])
        assert done.exit_code == 0, done.output
        return json.loads(done.output)

    nominal = simulated(tmp_path / "plain.csv", "--tool-radius", "0.5")
    with_edge = simulated(tmp_path / "edge.zarr", "--tool-edge", str(tmp_path / "edge.csv"))
    assert with_edge["tool_edge"]["radius_mm"] == 0.5
    assert abs(with_edge["form_error"]["rms_nm"] - nominal["form_error"]["rms_nm"]) < 1.0
    assert abs(with_edge["form_error"]["pv_nm"] - nominal["form_error"]["pv_nm"]) < 1.0


def test_a_tiled_run_refuses_the_edge(tmp_path):
    from tpkern.pipeline.run import ToolpathJob, check_tiled

    job = ToolpathJob(cloud=tmp_path / "c.zarr", out=tmp_path / "p.csv",
                      tool=tpkern.Tool(R_T), tool_edge=issue_edge())
    with pytest.raises(ToolpathParameterError, match="tiled runs do not take tool_edge"):
        check_tiled(job)


def test_correct_takes_the_edge_too(tmp_path):
    """tpkern correct --tool-edge: the pass's tool path is the edge-free one lifted by the
    edge's error (the corrected cloud is the same either way)."""
    from tpkern.io import write_cloud
    from tpkern.io.files import read_toolpath

    sphere = EvenAsphere(radius=-20.0)
    xy, grid = cartesian_disc(3.2, spacing=0.05)
    write_cloud(tpkern.Cloud(sphere.sample(xy), kind="grid", grid=grid), tmp_path / "n.zarr")
    measured = sphere.sample(xy)
    measured[:, 2] += 1e-4 * (xy[:, 0] ** 2 - xy[:, 1] ** 2) / 9  # 100 nm of astigmatism
    write_cloud(tpkern.Cloud(measured, kind="grid", grid=grid), tmp_path / "m.zarr")
    phi = np.linspace(-HALF, HALF, 201)
    rows = "\n".join(f"{np.degrees(p):.6f},{issue_delta(p) / NM:.6f}" for p in phi)
    (tmp_path / "edge.csv").write_text("angle_deg,delta_nm\n" + rows + "\n")
    runner = CliRunner()
    args = ["correct", str(tmp_path / "n.zarr"), str(tmp_path / "m.zarr"), "--tool-radius",
            "0.5", "--feed", "0.05", "--r-out", "2.5", "--remove", "none"]
    plain = runner.invoke(app, args + ["-o", str(tmp_path / "plain")])
    lifted = runner.invoke(app, args + ["-o", str(tmp_path / "edge"), "--tool-edge",
                                        str(tmp_path / "edge.csv")])
    assert plain.exit_code == 0 and lifted.exit_code == 0, lifted.output
    a = read_toolpath(tmp_path / "plain" / "toolpath.zarr")
    b = read_toolpath(tmp_path / "edge" / "toolpath.zarr")
    lift = b.Z - a.Z
    assert np.array_equal(a.X, b.X) and 30 * NM < lift.min() and lift.max() < 41 * NM

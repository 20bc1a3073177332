"""Tiled processing of chunked stores: the same path as in memory, restarts, Dask, halos.

Tolerances: the tiled path must equal the in-memory path within 1e-12 mm (1e-6 nm) in every
column; by construction (same points in the same order in every window) it is bit-identical.
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import tpkern
from tpkern.errors import HaloError
from tpkern.io import read_cloud, read_toolpath
from tpkern.io.chunked import open_chunked, write_binned, write_height_map
from tpkern.method.tool_center import offset_cloud
from tpkern.pipeline.tiled import TiledRun, generate_toolpath_tiled, normals_task
from tpkern.surfaces.analytic import CosineSurface
from tpkern.surfaces.sampling import halton_disc
from tpkern.types import GridInfo, Spiral, Tool

TOL_MM = 1e-12
TOOL = Tool(radius=0.5)
SPIRAL = Spiral(feed=0.05)


def height_map_store(path: Path, n: int = 601, chunk: int = 128, radius: float = 6.0) -> Path:
    """z1 b = 1 on an n x n map over [-radius, radius]^2, NaN outside the disc and in a ring
    of dropouts (2.0 < r < 2.05 mm), written as a chunked height map."""
    h = 2 * radius / (n - 1)
    x = -radius + np.arange(n) * h
    surface = CosineSurface(1.0)

    def rows():
        for i in range(0, n, 50):
            yy = x[i:i + 50, None]
            z = surface.height(x[None, :], yy)
            r = np.hypot(x[None, :], yy)
            z[(r > radius) | ((r > 2.0) & (r < 2.05))] = np.nan
            yield z

    write_height_map(path, rows(), GridInfo((-radius, -radius), (h, h), (n, n)), chunk=chunk)
    return path


@pytest.fixture(scope="module")
def grid_store(tmp_path_factory):
    return height_map_store(tmp_path_factory.mktemp("tiled") / "part.zarr")


def assert_same_path(a, b):
    assert len(a) == len(b)
    for name in ("c", "x", "y", "z", "X", "Z", "cx", "cy", "cz"):
        assert np.max(np.abs(getattr(a, name) - getattr(b, name))) <= TOL_MM, name


def test_height_map_tiles_give_the_in_memory_path(grid_store, tmp_path):
    # the seed's linear interpolation (Delaunay candidates); the fits are tested below
    out = tmp_path / "tiled.zarr"
    summary = generate_toolpath_tiled(grid_store, out, tool=TOOL, spiral=SPIRAL, tile_units=1,
                                      interp="linear")
    assert summary.stats.tiles["tiles"][0] >= 16 and summary.stats.tiles["tiles"][1] >= 16
    in_memory = tpkern.generate_toolpath(read_cloud(grid_store), tool=TOOL, spiral=SPIRAL,
                                         interp="linear")
    tiled = read_toolpath(out)
    assert_same_path(tiled, in_memory)
    assert summary.stats.points_used == in_memory.stats.points_used
    assert summary.stats.covered_radius == in_memory.stats.covered_radius
    assert not out.with_name(f".{out.name}.tpkern-work.zarr").exists()  # cleaned up


@pytest.mark.parametrize("interp, rake", [("cubic", 0.0), ("high-order", 5.0)])
def test_cubic_and_high_order_tiles_give_the_in_memory_path(grid_store, tmp_path, interp, rake):
    # quadratic-fit normals, cubic fits; high-order with a rake angle also has an axis zone,
    # solved from the points around the axis
    tool = Tool(radius=0.5, rake_angle=rake)
    out = tmp_path / "tiled.zarr"
    summary = generate_toolpath_tiled(grid_store, out, tool=tool, spiral=SPIRAL, tile_units=1,
                                      interp=interp)
    in_memory = tpkern.generate_toolpath(read_cloud(grid_store), tool=tool, spiral=SPIRAL,
                                         interp=interp)
    assert summary.stats.normals == in_memory.stats.normals == "quadratic-fit"
    assert summary.stats.axis_contact_points == in_memory.stats.axis_contact_points
    assert (summary.stats.axis_contact_points > 0) == (interp == "high-order")
    assert_same_path(read_toolpath(out), in_memory)
    surface = CosineSurface(1.0)  # the contact points lie on the surface (1 nm)
    assert np.abs(in_memory.cz - surface.height(in_memory.cx, in_memory.cy)).max() < 1e-6


@pytest.mark.parametrize("rake", [0.0, -25.0])
def test_a_sloped_axis_in_tiles_gives_the_in_memory_path(tmp_path, rake):
    # a surface tilted at the axis folds the tool-center cloud there: the axis zone is wide;
    # a negative rake adds the hole of centers with no point in their own rake plane, and
    # the zone grows ring by ring on the window around the axis as on the whole cloud
    xy = halton_disc(3.0, 40_000)
    surface = tpkern.surfaces.analytic.XYPolynomial({(1, 0): 0.05, (2, 0): 0.01, (0, 2): 0.02})
    points = surface.sample(xy)
    store = tmp_path / "tilted.zarr"
    write_binned(store, lambda: iter([points]), bin_points=2_000)
    out = tmp_path / "tiled.csv"
    tool = Tool(radius=0.5, rake_angle=rake)
    summary = generate_toolpath_tiled(store, out, tool=tool, spiral=SPIRAL, tile_units=1,
                                      interp="high-order")
    in_memory = tpkern.generate_toolpath(read_cloud(store), tool=tool, spiral=SPIRAL,
                                         interp="high-order")
    assert summary.stats.tiles["tiles"][0] >= 9
    assert summary.stats.axis_contact_points == in_memory.stats.axis_contact_points > 0
    assert_same_path(read_toolpath(out), in_memory)


def test_a_dropout_at_the_axis_in_tiles_gives_the_in_memory_path(tmp_path):
    # a central obstruction wider than the first axis window (small chunks): the window must
    # grow to the points the whole cloud uses for the slope on the axis and the contact solves
    n, radius = 301, 3.0
    h = 2 * radius / (n - 1)
    x = -radius + np.arange(n) * h
    surface = tpkern.surfaces.analytic.XYPolynomial({(1, 0): 0.05, (2, 0): 0.01, (0, 2): 0.02})
    z = surface.height(x[None, :], x[:, None])
    r = np.hypot(x[None, :], x[:, None])
    z[(r > radius) | (r < 0.8)] = np.nan
    store = tmp_path / "obstructed.zarr"
    write_height_map(store, iter([z]), GridInfo((-radius, -radius), (h, h), (n, n)), chunk=16)
    tool = Tool(radius=0.5, rake_angle=5.0)
    out = tmp_path / "tiled.csv"
    summary = generate_toolpath_tiled(store, out, tool=tool, spiral=SPIRAL, tile_units=4,
                                      halo=0.8)  # the hole: spiral points see across it
    in_memory = tpkern.generate_toolpath(read_cloud(store), tool=tool, spiral=SPIRAL)
    assert summary.stats.axis_contact_points == in_memory.stats.axis_contact_points > 0
    assert_same_path(read_toolpath(out), in_memory)


def test_tile_normals_and_offsets_equal_the_whole_clouds(grid_store, tmp_path):
    import zarr

    run = TiledRun(grid_store, tmp_path / "p.csv", tool=TOOL, spiral=SPIRAL, tile_units=1,
                   interp="linear")
    run.open_work()
    for tile in run.tiles:
        normals_task(run.job, tile)
    tiled = np.asarray(zarr.open_group(run.job.work)["center"][...]).reshape(-1, 3)
    points, _ = tpkern.clean_points(read_cloud(grid_store).points)
    whole = tpkern.tool_center_cloud(points, tpkern.estimate_normals(points, 5), TOOL)
    tiled = tiled[np.isfinite(tiled[:, 0])]
    assert tiled.shape == whole.shape
    assert np.max(np.abs(tiled - whole)) <= TOL_MM


def test_a_height_maps_pass_2_fits_every_center_its_spiral_points_could_read(grid_store,
                                                                             tmp_path):
    """A height map's tiles write no centers (pass 1 keeps shift boxes); pass 2 fits only the
    nodes whose center may lie near its spiral points. Against every center of the window,
    computed and searched by brute force: each center within the margin (in x and in y) of
    a spiral point is among those fitted, with the same bits, and none at the open edge."""
    import functools

    import zarr

    from tpkern.method.linear import radius_from_sectors
    from tpkern.method.spiral import spiral_checkpoints, with_r_out
    from tpkern.pipeline.tiled import CHECKPOINT_POINTS, tile_spiral
    from tpkern.pipeline.tiled_centers import AROUND_SPACINGS, centers_window
    from tpkern.progress import StepTimer

    run = TiledRun(grid_store, tmp_path / "p.csv", tool=TOOL, spiral=SPIRAL, tile_units=2)
    assert run.job.grid
    work = run.open_work()
    run.run_pass("normals", functools.partial(normals_task, run.job), run.tiles,
                 work.whole("done"), lambda tile, s: work.record_tile(tile.number, s))
    assert "center" not in zarr.open_group(run.job.work) and "shift_box" in work.group
    shift, reach = float(work.whole("shift").max()), float(work.whole("normal_reach").max())
    spiral = with_r_out(SPIRAL, radius_from_sectors(work.whole("sector_reach").max(axis=0)))
    checkpoints = spiral_checkpoints(spiral, CHECKPOINT_POINTS)
    halo, margin = shift + reach + run.job.halo_centers, AROUND_SPACINGS * run.job.spacing
    whole = np.asarray(read_cloud(grid_store).points)
    whole = whole[np.isfinite(whole[:, 2])]
    every = offset_cloud(whole, tpkern.method.normals.quadratic_fit_normals(
        whole), TOOL, by_ratios=True)  # a gridded cloud's rake planes: from ratios
    checked = 0
    for tile in run.tiles[::3]:
        batches = list(tile_spiral(run.cloud, run.job, tile, spiral, checkpoints))
        if not batches:
            continue
        xy = np.concatenate([b for _, b in batches])
        kw = dict(timer=StepTimer(), normal_reach=reach)
        near = centers_window(run.cloud, run.job, tile, halo, None, xy, margin, **kw)
        inside = centers_window(run.cloud, run.job, tile, halo, **kw)  # every center
        assert near.margin == margin and not np.isfinite(inside.margin)
        assert len(near.centers) < len(inside.centers)
        close = np.zeros(len(inside.centers), dtype=bool)
        for q in xy:
            close |= np.abs(inside.centers[:, :2] - q).max(axis=1) < margin
        kept = {tuple(c) for c in near.centers}
        assert all(tuple(c) in kept for c in inside.centers[close])
        # the same bits as the whole cloud's centers, point for point
        rows = {tuple(p[:2]): k for k, p in enumerate(whole)}
        at = np.array([rows[tuple(p[:2])] for p in near.surface])
        assert np.array_equal(near.centers, every[at])
        checked += int(close.sum())
    assert checked > 1000


def test_scattered_bins_give_the_in_memory_path(tmp_path):
    xy = halton_disc(4.0, 60_000)
    points = CosineSurface(1.0).sample(xy)
    store = tmp_path / "halton.zarr"
    write_binned(store, lambda: iter([points[:25_000], points[25_000:]]), bin_points=2_000)
    assert open_chunked(store).units[0] * open_chunked(store).units[1] >= 16
    out = tmp_path / "tiled.csv"
    summary = generate_toolpath_tiled(store, out, tool=TOOL, spiral=SPIRAL, tile_units=1)
    assert summary.stats.tiles["tiles"][0] >= 16
    cloud = read_cloud(store)
    assert len(cloud) == len(points)  # every point kept, in bin order
    in_memory = tpkern.generate_toolpath(cloud, tool=TOOL, spiral=SPIRAL)
    assert_same_path(read_toolpath(out), in_memory)


def tiled_and_whole(store: Path, tmp_path: Path, options: list):
    """The same toolpath command in tiles (two chunks a side) and in memory: both outputs."""
    from typer.testing import CliRunner

    from tpkern_cli import app

    runner = CliRunner()
    results = []
    for name, mode in (("t.pmc", ["--tiled", "--tile-chunks", "2"]), ("m.pmc", ["--in-memory"])):
        done = runner.invoke(app, ["toolpath", str(store), "-o", str(tmp_path / name), *mode,
                                   *options])
        assert done.exit_code == 0, done.output
        results.append(done.output)
    return results


@pytest.mark.parametrize("timed", [False, True])
def test_program_from_tiles_equals_the_in_memory_program(grid_store, tmp_path, timed):
    """The same program whether the path came in tiles or whole; with a machine profile both
    play the same schedule (a tiled run once refused --machine)."""
    from tpkern.controller.machine import EXAMPLE_PROFILE

    common = ["--tool-radius", "0.5", "--feed", "0.05", "--dialect", "power-pmac-rotary", "-q"]
    if timed:
        common += ["--machine", str(EXAMPLE_PROFILE)]
    tiled_and_whole(grid_store, tmp_path, common)
    text = (tmp_path / "t.pmc").read_text()
    assert text == (tmp_path / "m.pmc").read_text()
    assert "open rotary" in text
    assert ("// schedule: the fastest within" in text) == timed
    if not timed:  # the tiled run's page draws its maps and path too, from the path written
        page = (tmp_path / "t.pmc.report.html").read_text()
        assert "Tool tip height Z over XY" in page and "The path over XY" in page
        assert "page drawn from" in page


def test_a_tolerance_in_tiles_picks_the_in_memory_step(grid_store, tmp_path):
    """--tolerance on a chunked store (once refused): each step tried is a tiled run; the
    program equals the in-memory run's, its predicted e_max within the budget."""
    tiled, _ = tiled_and_whole(grid_store, tmp_path, [
        "--tool-radius", "0.5", "--feed", "0.05", "--dialect", "power-pmac", "--tolerance", "2",
        "--axes", "xzc"])
    assert (tmp_path / "t.pmc").read_text() == (tmp_path / "m.pmc").read_text()
    e_max = float(re.search(r"e_max\s+([0-9.e+-]+)\s+nm", tiled).group(1))
    assert e_max <= 2.0


def test_halo_too_small_is_an_error_not_a_seam(grid_store, tmp_path):
    out = tmp_path / "p.csv"
    with pytest.raises(HaloError, match="halo"):
        generate_toolpath_tiled(grid_store, out, tool=TOOL, spiral=SPIRAL, tile_units=1,
                                halo=0.001)
    assert not out.exists()


def test_halo_check_catches_a_sparse_neighbourhood(tmp_path):
    # a lone point far from the rest: its neighbours lie beyond the halo of its tile
    xy = halton_disc(1.0, 4_000)
    xy = np.vstack([xy, [[6.0, 0.0]]])
    store = tmp_path / "sparse.zarr"
    write_binned(store, lambda: iter([CosineSurface(1.0).sample(xy)]), bin_points=500)
    with pytest.raises(HaloError, match="rerun with a halo") as caught:
        generate_toolpath_tiled(store, tmp_path / "p.csv", tool=TOOL,
                                spiral=Spiral(feed=0.05, r_out=0.5), tile_units=1, halo=0.05)
    assert "x = 6.000000" in str(caught.value)


def _done_tiles(work: Path) -> int:
    return len(list((work / "done" / "c").glob("*"))) if (work / "done" / "c").exists() else 0


def test_a_killed_run_resumes_and_ends_identical(tmp_path):
    store = height_map_store(tmp_path / "big.zarr", n=1201, chunk=100)
    args = [sys.executable, "-m", "tpkern_cli", "toolpath", str(store), "--tiled",
            "--tile-chunks", "1", "--tool-radius", "0.5", "--feed", "0.05", "-q"]
    reference = tmp_path / "reference.csv"
    subprocess.run([*args, "-o", str(reference)], check=True, capture_output=True)

    out = tmp_path / "resumed.csv"
    work = out.with_name(f".{out.name}.tpkern-work.zarr")
    child = subprocess.Popen([*args, "-o", str(out)], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while _done_tiles(work) < 5 and child.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert child.poll() is None, "the run ended before it could be stopped"
    os.kill(child.pid, signal.SIGKILL)  # a hard stop: no clean-up runs
    child.wait()
    stopped_at = _done_tiles(work)
    assert 5 <= stopped_at < 169
    assert not out.exists()  # nothing half-written

    resumed = subprocess.run([*args[:-1], "-o", str(out)], capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    assert "resumed with" in resumed.stderr
    assert out.read_bytes() == reference.read_bytes()
    assert not work.exists()


def test_a_changed_option_starts_the_work_over(grid_store, tmp_path):
    out = tmp_path / "p.csv"
    run = TiledRun(grid_store, out, tool=TOOL, spiral=SPIRAL, tile_units=1)
    run.open_work()
    normals_task(run.job, run.tiles[0])
    assert TiledRun(grid_store, out, tool=TOOL, spiral=SPIRAL, tile_units=1).open_work().reopened
    other = TiledRun(grid_store, out, tool=Tool(radius=0.6), spiral=SPIRAL, tile_units=1)
    assert not other.open_work().reopened


def test_local_cluster_equals_in_process(grid_store, tmp_path):
    distributed = pytest.importorskip("distributed")
    out_here = tmp_path / "here.zarr"
    generate_toolpath_tiled(grid_store, out_here, tool=TOOL, spiral=SPIRAL, tile_units=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        out_there = tmp_path / "cluster.zarr"
        summary = generate_toolpath_tiled(grid_store, out_there, tool=TOOL, spiral=SPIRAL,
                                          tile_units=2, scheduler=client)
    assert summary.stats.tiles["scheduler"].startswith("dask cluster")
    assert_same_path(read_toolpath(out_there), read_toolpath(out_here))


def test_dask_processes_equal_in_process_and_threads_are_refused(grid_store, tmp_path):
    pytest.importorskip("dask")
    from tpkern.errors import ToolpathParameterError

    here = tmp_path / "here.csv"
    there = tmp_path / "processes.csv"
    generate_toolpath_tiled(grid_store, here, tool=TOOL, spiral=SPIRAL, tile_units=2)
    generate_toolpath_tiled(grid_store, there, tool=TOOL, spiral=SPIRAL, tile_units=2,
                            scheduler="processes")
    assert there.read_bytes() == here.read_bytes()
    # Taichi asserts its kernels compile on the main thread: a fresh process running tiles
    # on Dask's threads died with that assertion; now it is one clear line
    with pytest.raises(ToolpathParameterError, match="main thread only"):
        generate_toolpath_tiled(grid_store, tmp_path / "t.csv", tool=TOOL, spiral=SPIRAL,
                                tile_units=2, scheduler="threads")
    assert not (tmp_path / "t.csv").exists()


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_real_dask_cluster_through_the_cli_equals_the_inline_run(grid_store, tmp_path):
    """`dask scheduler` and `dask worker --nworkers 2` as processes of their own, the CLI as
    a user runs it: this ended in "No clients found" (as_completed looked for a default
    client; ours is not the default)."""
    pytest.importorskip("distributed")
    import shutil
    import subprocess
    import sys
    import time

    dask_cli = shutil.which("dask", path=str(Path(sys.executable).parent))
    tpkern_cli = shutil.which("tpkern", path=str(Path(sys.executable).parent))
    if not dask_cli or not tpkern_cli:
        pytest.skip("the dask and tpkern commands are not installed beside this Python")
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    scheduler = subprocess.Popen([dask_cli, "scheduler", "--host", "127.0.0.1", "--port",
                                  str(port), "--no-dashboard"], stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL)
    worker = None
    try:
        from distributed import Client

        worker = subprocess.Popen([dask_cli, "worker", address, "--nworkers", "2",
                                   "--nthreads", "1", "--no-dashboard"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 60
        while True:  # until both workers have joined
            try:
                with Client(address, timeout="5s") as client:
                    if len(client.scheduler_info()["workers"]) >= 2:
                        break
            except OSError:
                pass
            assert time.monotonic() < deadline, "the Dask workers did not start"
            time.sleep(0.5)
        common = ["--tiled", "--tile-chunks", "2", "--feed", "0.05", "--tool-radius", "0.5",
                  "-q"]
        there = subprocess.run([tpkern_cli, "toolpath", str(grid_store), "-o",
                                str(tmp_path / "cluster.csv"), "--scheduler", address, *common],
                               capture_output=True, text=True, timeout=300)
        assert there.returncode == 0, there.stderr
        here = subprocess.run([tpkern_cli, "toolpath", str(grid_store), "-o",
                               str(tmp_path / "inline.csv"), *common],
                              capture_output=True, text=True, timeout=300)
        assert here.returncode == 0, here.stderr
        assert (tmp_path / "cluster.csv").read_bytes() == (tmp_path / "inline.csv").read_bytes()
    finally:
        for process in (worker, scheduler):
            if process is not None:
                process.terminate()
                try:
                    process.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    process.kill()


def test_memory_limit_sets_the_tile_size(grid_store, tmp_path):
    small = TiledRun(grid_store, tmp_path / "a.csv", memory_limit=0.52e9)
    large = TiledRun(grid_store, tmp_path / "b.csv", memory_limit=4e9)
    assert len(small.tiles) > len(large.tiles) >= 1
    from tpkern.errors import ToolpathParameterError

    # the message says what the fixed part needs and what limit would do, and that limit does
    with pytest.raises(ToolpathParameterError, match=r"0.50 GB fixed") as info:
        TiledRun(grid_store, tmp_path / "c.csv", memory_limit=0.3e9)
    enough = float(re.search(r"memory_limit of ([0-9.]+) GB or more", str(info.value)).group(1))
    assert len(TiledRun(grid_store, tmp_path / "d.csv", memory_limit=enough * 1e9).tiles) >= 1


def test_memory_sizes_parse():
    from tpkern_cli._common import parse_bytes

    assert parse_bytes("2GB") == 2e9
    assert parse_bytes("800MB") == 8e8
    assert parse_bytes("1.5GiB") == 1.5 * 2 ** 30
    assert parse_bytes("3e9") == 3e9
    with pytest.raises(ValueError, match="memory-limit"):
        parse_bytes("lots")


# -- ingest at scale -------------------------------------------------------------------------
def test_chunked_ingest_streams_grids_and_point_lists(tmp_path):
    from tpkern.io.ingest import ingest_chunked

    g = np.linspace(-2.0, 2.0, 301)
    x, y = np.meshgrid(g, g)
    z = CosineSurface(1.0).height(x, y)
    z[np.hypot(x, y) > 2.0] = np.nan
    np.save(tmp_path / "map.npy", z)
    done = ingest_chunked(tmp_path / "map.npy", tmp_path / "map.zarr", spacing=g[1] - g[0],
                          chunk=64)
    assert done == {"layout": "height-map", "points": int(np.isfinite(z).sum()),
                    "streamed": True}
    stored = open_chunked(tmp_path / "map.zarr")
    assert stored.chunk == (64, 64)
    np.testing.assert_array_equal(np.asarray(stored.height[...]), z)

    finite = np.isfinite(z)
    rows = np.column_stack([x[finite], y[finite], z[finite]])
    np.save(tmp_path / "rows.npy", rows)
    np.savetxt(tmp_path / "rows.csv", rows, delimiter=",", header="x,y,z", comments="",
               fmt="%.17g")
    for name in ("rows.npy", "rows.csv"):
        done = ingest_chunked(tmp_path / name, tmp_path / f"{name}.zarr", bin_points=3000)
        assert done["layout"] == "binned" and done["points"] == rows.shape[0]
        back = read_cloud(tmp_path / f"{name}.zarr").points
        order = np.lexsort((back[:, 0], back[:, 1]))
        np.testing.assert_array_equal(back[order], rows[np.lexsort((rows[:, 0], rows[:, 1]))])


def test_chunked_ingest_of_x3p_streams_rows_and_checks_the_checksum(tmp_path):
    from tpkern.io.ingest import ingest_chunked
    from tpkern.plugin.registry import get_registry

    g = np.linspace(-1.0, 1.0, 201)
    x, y = np.meshgrid(g, g)
    z = 1e-3 * x * y
    z[::17, ::13] = np.nan
    cloud = tpkern.Cloud(np.column_stack([x.ravel(), y.ravel(), z.ravel()]), kind="grid",
                         grid=GridInfo((-1.0, -1.0), (g[1] - g[0],) * 2, (201, 201)))
    get_registry().source("x3p").write(cloud, tmp_path / "m.x3p")
    done = ingest_chunked(tmp_path / "m.x3p", tmp_path / "m.zarr", chunk=64)
    assert done["streamed"] and done["layout"] == "height-map"
    whole = get_registry().source("x3p").open(tmp_path / "m.x3p")
    np.testing.assert_array_equal(read_cloud(tmp_path / "m.zarr").points, whole.points)


def test_chunked_ingest_names_a_bad_line(tmp_path):
    from tpkern.errors import CloudFormatError
    from tpkern.io.ingest import ingest_chunked

    lines = ["x y z"] + [f"{i} {i % 7} 0.5" for i in range(50)]
    lines[31] = "4 oops 0.5"
    (tmp_path / "bad.xyz").write_text("\n".join(lines) + "\n")
    with pytest.raises(CloudFormatError, match="line 32"):
        ingest_chunked(tmp_path / "bad.xyz", tmp_path / "bad.zarr")
    assert not (tmp_path / "bad.zarr").exists()


def test_a_probe_scan_goes_to_a_chunked_store_through_its_source(tmp_path):
    """The chunked ingest used to read any .csv as x y z itself: a probe's rho,theta,z scan
    (as the probe writes it, with its header) came out as nonsense points. It now picks the
    reader as every command does: the source that recognises the file."""
    from tpkern.io.files import read_cloud
    from tpkern.io.ingest import ingest_chunked
    from tpkern.surfaces.sampling import spiral_scan
    from tpkern_plugins.sources.spiral_probe import SpiralProbeSource

    xy = spiral_scan(1.0, 0.02, 0.02)
    rho, theta = np.hypot(*xy.T), np.degrees(np.arctan2(xy[:, 1], xy[:, 0]))
    path = tmp_path / "scan.csv"
    np.savetxt(path, np.column_stack([rho, theta, 0.01 * rho ** 2]), delimiter=",",
               header="rho,theta,z", comments="", fmt="%.17g")
    done = ingest_chunked(path, tmp_path / "scan.zarr", bin_points=500)
    stored = read_cloud(tmp_path / "scan.zarr").points
    expected = SpiralProbeSource().open(path).points
    assert done["layout"] == "binned" and done["points"] == len(expected)
    order = np.lexsort(stored.T[::-1])
    assert np.array_equal(stored[order], expected[np.lexsort(expected.T[::-1])])


def lenslet_store(path: Path, surface, n: int, chunk: int, radius: float = 3.0) -> Path:
    """A lenslet array on an n x n height map over [-radius, radius]^2, NaN outside the
    disc, in chunks of ``chunk`` nodes."""
    h = 2 * radius / (n - 1)
    x = -radius + np.arange(n) * h

    def rows():
        for i in range(0, n, 50):
            yy, xx = np.meshgrid(x[i:i + 50], x, indexing="ij")
            z = surface.height(xx, yy)
            z[np.hypot(xx, yy) > radius] = np.nan
            yield z

    write_height_map(path, rows(), GridInfo((-radius, -radius), (h, h), (n, n)), chunk=chunk)
    return path


@pytest.mark.parametrize("lattice, rake", [("square", 0.0), ("hexagonal", 5.0)])
def test_lenslets_in_tiles_give_the_in_memory_envelope(tmp_path, lattice, rake):
    """Where the cloud folds, tiles compute the no-gouge envelope as the whole cloud does:
    the residual threshold counted out of every tile's residuals, the flanks joined across
    windows. 16+ tiles, each window smaller than the cloud; every column bit for bit, and
    the fold and envelope counts (the first fold's position is the first tile's)."""
    from tpkern.method.folds import fold_messages, fold_notes
    from tpkern.surfaces.analytic import LensletArray

    surface = LensletArray(1.0, 2.0, lattice, convex=lattice != "square")
    store = lenslet_store(tmp_path / "lenslets.zarr", surface, n=241, chunk=60)
    tool, spiral = Tool(0.3, rake), Spiral(r_out=2.5, feed=0.03)
    summary = generate_toolpath_tiled(store, tmp_path / "tiled.zarr", tool=tool,
                                      spiral=spiral, tile_units=1)
    whole = tpkern.generate_toolpath(read_cloud(store), tool=tool, spiral=spiral)
    tiled = read_toolpath(tmp_path / "tiled.zarr")
    assert summary.stats.tiles["tiles"][0] >= 16
    for name in ("z", "cx", "cy", "cz", "X", "Z", "c"):
        assert np.array_equal(getattr(tiled, name), getattr(whole, name)), name
    counts = {k: v for k, v in whole.stats.folds.items() if k != "first_xy_mm"}
    assert {k: summary.stats.folds[k] for k in counts} == counts
    assert counts["envelope_points"] > 1000 and counts["flanks"] > 20
    assert fold_messages(summary.stats.folds) == []
    assert "take the no-gouge envelope" in fold_notes(summary.stats.folds)[0]


def test_a_step_the_normals_miss_takes_the_envelope_in_tiles_too(tmp_path):
    """A 1 um step at 24 um spacing, which only the flank fits see (see test_nonsmooth): the
    tiles' interpolation leaning on a straddling fit takes the envelope as in memory, read
    from the flanks pass's residuals; no gouge, every column bit for bit."""
    from tpkern.surfaces.analytic import StepSurface
    from tpkern.testing.reference import exact_envelope_height

    surface = StepSurface(1e-3, 0.05, 0.01)
    store = lenslet_store(tmp_path / "step.zarr", surface, n=135, chunk=34, radius=1.6)
    tool, spiral = Tool(0.5), Spiral(r_out=1.1, feed=0.02)
    summary = generate_toolpath_tiled(store, tmp_path / "tiled.zarr", tool=tool,
                                      spiral=spiral, tile_units=1)
    whole = tpkern.generate_toolpath(read_cloud(store), tool=tool, spiral=spiral)
    tiled = read_toolpath(tmp_path / "tiled.zarr")
    assert summary.stats.tiles["tiles"][0] >= 9
    for name in ("z", "cx", "cy", "cz"):
        assert np.array_equal(getattr(tiled, name), getattr(whole, name)), name
    exact = exact_envelope_height(surface, np.column_stack([tiled.x, tiled.y]), 0.5, 0.0)
    assert (tiled.z - exact).min() * 1e6 >= -1.0


def test_a_smooth_tiled_run_finds_no_folds(tmp_path):
    smooth = generate_toolpath_tiled(height_map_store(tmp_path / "smooth.zarr", n=201),
                                     tmp_path / "smooth.csv", tool=Tool(0.5),
                                     spiral=Spiral(r_out=4.0, feed=0.1), tile_units=1)
    assert smooth.stats.folds is None


def test_an_interrupted_envelope_resumes_and_ends_identical(tmp_path, monkeypatch):
    """The envelope's passes record their tiles as the others do: a run stopped in the
    labels pass skips what it finished when started again, and its path is the in-memory
    one. (Its tasks travel to worker processes: the pass's scale pickles.)"""
    import pickle

    import tpkern.pipeline.tiled as tiled_module
    from tpkern.surfaces.analytic import LensletArray

    store = lenslet_store(tmp_path / "lenslets.zarr", LensletArray(1.0, 2.0), n=161, chunk=40)
    options = {"tool": Tool(0.3), "spiral": Spiral(r_out=2.5, feed=0.05), "tile_units": 1}
    real, calls = tiled_module.labels_task, []

    calls_scale = []

    def stopping(job, scale, tile):
        calls.append(tile.number)
        calls_scale.append(scale)
        if len(calls) > 3:
            raise RuntimeError("stopped")
        return real(job, scale, tile)

    monkeypatch.setattr(tiled_module, "labels_task", stopping)
    with pytest.raises(RuntimeError, match="stopped"):
        generate_toolpath_tiled(store, tmp_path / "resumed.zarr", **options)
    monkeypatch.undo()
    summary = generate_toolpath_tiled(store, tmp_path / "resumed.zarr", **options)
    tiles = summary.stats.tiles["tiles"][0]
    assert summary.stats.tiles["resumed"] == {"normals": tiles, "flanks": tiles, "labels": 3,
                                              "heights": 0}
    whole = tpkern.generate_toolpath(read_cloud(store), tool=options["tool"],
                                     spiral=options["spiral"])
    assert summary.stats.folds["envelope_points"] == whole.stats.folds["envelope_points"] > 0
    tiled = read_toolpath(tmp_path / "resumed.zarr")
    for name in ("z", "cx", "cy", "cz"):
        assert np.array_equal(getattr(tiled, name), getattr(whole, name)), name
    scale = calls_scale[0]
    assert pickle.loads(pickle.dumps(scale)) == scale


def test_the_order_statistic_counted_in_blocks_is_numpys(rng):
    """The tiled run's threshold: the k-th smallest of values seen block by block, by radix
    counting over their bits, equals numpy.partition's (exactly), ties and zeros included;
    a rule that a whole bucket decides stops early with the same answer."""
    from tpkern.pipeline.tiled_envelope import order_statistic

    values = np.concatenate([rng.lognormal(-20, 3, 5000), np.zeros(300),
                             np.full(200, 3.5e-9), rng.uniform(0, 1e-3, 2000)])
    rng.shuffle(values)
    blocks = lambda: iter(np.array_split(values, 7))  # noqa: E731
    for rank in (0, 1, 299, 300, 4321, values.size - 1):
        exact = np.partition(values, rank)[rank]
        assert order_statistic(blocks, rank, lambda q: q) == exact
        assert order_statistic(blocks, rank, lambda q: max(1e-7, 6 * q)) == max(1e-7, 6 * exact)


def test_the_chunk_cache_serves_the_windows_bytes_and_decodes_each_shared_chunk_once(
        grid_store):
    """Windows read through the run's chunk cache are the store's own heights, to the bit;
    the tiles of one row decode the chunks they share once (a window spans its tile and a
    chunk each side); a cache too small for one window still serves the right heights."""
    from tpkern.io.chunk_cache import keeping_chunks
    from tpkern.pipeline.tiles import plan_tiles

    cloud = open_chunked(grid_store)
    tiles = plan_tiles(cloud.units, 1)
    row = [t for t in tiles if t.uy0 == 1]
    direct = [cloud.window(t, 0.2) for t in row]
    chunk = 8 * cloud.chunk[0] * cloud.chunk[1]
    for capacity, most in ((9 * chunk, 3 * (len(row) + 2)), (chunk, None)):
        with keeping_chunks(capacity) as cache:
            cached = [cloud.window(t, 0.2) for t in row]
        for a, b in zip(direct, cached):
            assert np.array_equal(a.points, b.points) and np.array_equal(a.owned, b.owned)
        if most is not None:
            assert cache.decoded <= most < 9 * len(row)  # each window spans 3 x 3 chunks
    with keeping_chunks(9 * chunk) as cache:
        pass
    cloud.window(row[0], 0.2)
    assert cache.decoded == 0  # outside the run, no cache

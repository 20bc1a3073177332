"""A map beyond one machine's memory through a Dask LocalCluster: wall time, each worker's
peak memory, and the path against the exact one.

Writes z1 b = 1 on an n x n map over [-10, 10]^2 mm (bench_scaling.py's store; n = 31623 is
1E9 nodes, 8 GB of heights) unless it exists, starts a LocalCluster of ``--workers`` worker
processes (one thread each, each with the memory limit ``--memory-limit`` / workers), and
runs issue 41's tiled command on it (r_T 1, feed 0.01, r_out 9.5, 1 degree). Prints the
wall time, each worker's peak RSS (read in the worker), and e_max of the tool-center heights
against :func:`tpkern.testing.reference.exact_envelope_height` at every spiral point.

    python bench/tiled_cluster.py /tmp/scale/z1_31623.zarr --n 31623 --workers 2
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))


def worker_peak_gb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6


def main() -> None:
    import distributed
    from bench_scaling import make_store
    from tiled_1e8 import exact_error_nm

    import tpkern
    from tpkern.pipeline.tiled import generate_toolpath_tiled
    from tpkern.runtime import keep_freed_memory
    from tpkern_cli._common import parse_bytes

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("store", type=Path)
    parser.add_argument("--n", type=int, default=31623, help="nodes a side, if writing it")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--memory-limit", default="4GB", help="all workers together")
    parser.add_argument("--out", type=Path, default=Path("cluster_path.csv"))
    args = parser.parse_args()
    if not args.store.exists():
        start = time.perf_counter()
        points = make_store(args.store, args.n)
        print(f"wrote {args.store}: {points:,} points in {time.perf_counter() - start:.0f} s")
    limit = parse_bytes(args.memory_limit)
    with distributed.LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                                  memory_limit=limit / args.workers,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        client.run(keep_freed_memory)
        start = time.perf_counter()
        summary = generate_toolpath_tiled(
            args.store, args.out, tool=tpkern.Tool(radius=1.0),
            spiral=tpkern.Spiral(feed=0.01, r_out=9.5, angle_step=1.0), memory_limit=limit,
            scheduler=client)
        wall = time.perf_counter() - start
        peaks = client.run(worker_peak_gb)
    print(f"points {summary.stats.points_used:,}, tiles {summary.stats.tiles['tiles']}, "
          f"wall {wall:.1f} s")
    share = limit / args.workers / 1e9
    for address, peak in sorted(peaks.items()):
        print(f"  worker {address}: peak RSS {peak:.2f} GB (its limit {share:.2f} GB)")
    e_max, nan = exact_error_nm(args.out)
    print(f"e_max against the exact path: {e_max:.4f} nm; NaN heights: {nan}")


if __name__ == "__main__":
    main()

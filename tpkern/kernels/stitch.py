"""Triangulating the strip between two neighbouring turns of a spiral scan.

Two polylines, the outer turn o[0..n_o) and the inner turn i[0..n_i), are stitched by the
shortest-diagonal rule (Christiansen & Sederberg 1978): from the edge (o[a], i[b]) the next
triangle adds whichever of o[a+1] and i[b+1] closes the shorter new edge. The walk is serial
(one pass over both turns); it is O(N) and runs once per scan. Its twin is scipy's Delaunay
triangulation of the scan, whose triangles inside the scan it must reproduce (the tests).
"""
import taichi as ti


@ti.kernel
def stitch_turns(point_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2), outer_count: ti.i32,
                 inner_first: ti.i32, triangles: ti.types.ndarray(dtype=ti.i32, ndim=2)) -> ti.i32:
    """Outer turn: points 0..outer_count-1; inner: inner_first..N-1 (one turn on)."""
    written = 0
    ti.loop_config(serialize=True)
    for _ in range(1):
        a = 0
        b = inner_first
        last_a = outer_count - 1
        last_b = point_xyz.shape[0] - 1
        while a < last_a or b < last_b:
            take_outer = b >= last_b
            if a < last_a and b < last_b:
                dxo = point_xyz[a + 1, 0] - point_xyz[b, 0]
                dyo = point_xyz[a + 1, 1] - point_xyz[b, 1]
                dxi = point_xyz[a, 0] - point_xyz[b + 1, 0]
                dyi = point_xyz[a, 1] - point_xyz[b + 1, 1]
                take_outer = dxo * dxo + dyo * dyo <= dxi * dxi + dyi * dyi
            triangles[written, 0] = a
            triangles[written, 1] = b
            if take_outer:
                triangles[written, 2] = a + 1
                a += 1
            else:
                triangles[written, 2] = b + 1
                b += 1
            written += 1
    return written

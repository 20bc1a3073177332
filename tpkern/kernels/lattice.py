"""A square lattice's nodes from its points: every point's node (i, j) and the node image
(the point at each node), in one pass each; the host side is
:func:`tpkern.method.neighbours.lattice_nodes`."""
import taichi as ti


@ti.kernel
def assign_nodes(point_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2), x0: ti.f64, y0: ti.f64,
                 inv_h: ti.f64, slack: ti.f64,
                 node_i: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 node_j: ti.types.ndarray(dtype=ti.i32, ndim=1)) -> ti.i32:
    """Each point's node from the corner (x0, y0) at spacing 1 / inv_h; how many lie more
    than ``slack`` spacings off their node (NaN counts as off)."""
    off = 0
    for q in range(point_xyz.shape[0]):
        u = (point_xyz[q, 0] - x0) * inv_h
        v = (point_xyz[q, 1] - y0) * inv_h
        iu = ti.round(u)
        iv = ti.round(v)
        if not (ti.abs(u - iu) <= slack and ti.abs(v - iv) <= slack):
            off += 1
            iu, iv = 0.0, 0.0
        node_i[q] = ti.cast(iu, ti.i32)
        node_j[q] = ti.cast(iv, ti.i32)
    return off


@ti.kernel
def fill_image(node_i: ti.types.ndarray(dtype=ti.i32, ndim=1),
               node_j: ti.types.ndarray(dtype=ti.i32, ndim=1),
               image: ti.types.ndarray(dtype=ti.i32, ndim=2)) -> ti.i32:
    """The point at every node (``image`` starts at -1); how many nodes got two points."""
    twice = 0
    for q in range(node_i.shape[0]):
        before = ti.atomic_max(image[node_j[q], node_i[q]], q)
        if before >= 0:
            twice += 1
    return twice

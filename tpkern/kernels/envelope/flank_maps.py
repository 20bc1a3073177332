"""Which smooth points, and which flanks, lie under the nose: a raster of each cell's nearest
smooth point (:func:`nearest_map`), the other flanks' nearest points at the cells in or next to
a kink's gap (:func:`gap_flank_map`), and the lookups a nose sample makes in them."""
import taichi as ti

from ..hashgrid import INDEX_NONE, cell_coords, grown, nearest_neighbours, nearest_side

GAP_NEIGHBOURS = 16  # smooth points a gap's sample searches for the other flanks
OTHER_FLANKS = 3     # ... keeping up to this many (four cells meet at a square lattice's corner)
FLANKS = OTHER_FLANKS + 1
MAP_RINGS = 8        # the raster's searches stop this many index cells out
GAP_UNKNOWN = -2     # a raster cell far from every gap: its samples' other flanks not looked up


@ti.func
def nearest_one(qx: ti.f64, qy: ti.f64, cell_xy: ti.template(), cell_start: ti.template(),
                cell_point: ti.template(), origin_x: ti.f64, origin_y: ti.f64, cell_size: ti.f64,
                nx: ti.i32, ny: ti.i32, rings: ti.i32):
    """The nearest indexed point of (qx, qy) and its squared distance: the search of
    :func:`.hashgrid.nearest_neighbours` for k = 1, without its k-long lists, its block
    growing at most ``rings`` cells beyond the home cell (0: no limit); (INDEX_NONE, inf)
    where that block cannot tell."""
    best_d2 = ti.math.inf
    best_i = INDEX_NONE
    hx, hy = cell_coords(qx, qy, origin_x, origin_y, cell_size, nx, ny)
    x0, x1 = ti.max(hx - 1, 0), ti.min(hx + 1, nx - 1)
    y0, y1 = ti.max(hy - 1, 0), ti.min(hy + 1, ny - 1)
    xa, xb, ya, yb = x0, x1, y0, y1
    searching = True
    while searching:
        for iy in range(ya, yb + 1):
            for s in range(cell_start[iy * nx + xa], cell_start[iy * nx + xb + 1]):
                ex = cell_xy[s, 0] - qx
                ey = cell_xy[s, 1] - qy
                d2 = ex * ex + ey * ey
                j = cell_point[s]
                if d2 < best_d2 or (d2 == best_d2 and j < best_i):
                    best_d2 = d2
                    best_i = j
        side, gap = nearest_side(qx, qy, x0, x1, y0, y1, origin_x, origin_y, cell_size, nx, ny)
        if side < 0 or best_d2 < gap * gap:
            searching = False
        else:
            x0, x1, y0, y1, xa, xb, ya, yb = grown(side, x0, x1, y0, y1)
            if rings > 0 and (x0 < hx - rings or x1 > hx + rings or y0 < hy - rings
                              or y1 > hy + rings):
                searching = False  # stopped short: what it holds may not be the nearest
                best_i = INDEX_NONE
                best_d2 = ti.math.inf
    return best_i, best_d2


@ti.kernel
def nearest_map(origin_x: ti.f64, origin_y: ti.f64, step: ti.f64, i0: ti.i32, j0: ti.i32,
                gap: ti.f64, cell_xy: ti.types.ndarray(dtype=ti.f64, ndim=2),
                cell_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
                cell_point: ti.types.ndarray(dtype=ti.i32, ndim=1),
                index_x: ti.f64, index_y: ti.f64, cell_size: ti.f64, nx: ti.i32, ny: ti.i32,
                filled: ti.types.ndarray(dtype=ti.i32, ndim=2),
                out: ti.types.ndarray(dtype=ti.i32, ndim=2),
                covered: ti.types.ndarray(dtype=ti.i8, ndim=2)):
    """out[i, j]: the smooth point nearest the centre of raster cell (i0 + i, j0 + j) (rows
    in y; a tile's part of the cloud's raster starts at (i0, j0)); -1 where none lies within
    MAP_RINGS cells of the index (the sample then searches). covered[i, j]: 1 where that
    point lies within ``gap`` of the centre. ``filled`` (ny + 1, nx + 1): the index cells'
    summed-area table of points, which tells an empty block (off the cloud) at once."""
    for i, j in out:
        x = origin_x + (j0 + j + 0.5) * step
        y = origin_y + (i0 + i + 0.5) * step
        hx, hy = cell_coords(x, y, index_x, index_y, cell_size, nx, ny)
        lo_x = ti.max(hx - MAP_RINGS, 0)
        hi_x = ti.min(hx + MAP_RINGS, nx - 1) + 1
        lo_y = ti.max(hy - MAP_RINGS, 0)
        hi_y = ti.min(hy + MAP_RINGS, ny - 1) + 1
        s = INDEX_NONE
        d2 = ti.math.inf
        if (filled[hi_y, hi_x] - filled[lo_y, hi_x] - filled[hi_y, lo_x]
                + filled[lo_y, lo_x]) > 0:
            s, d2 = nearest_one(x, y, cell_xy, cell_start, cell_point, index_x, index_y,
                                cell_size, nx, ny, MAP_RINGS)
        out[i, j] = -1 if s == INDEX_NONE else s
        covered[i, j] = ti.cast(1 if d2 <= gap * gap else 0, ti.i8)


@ti.func
def other_flanks(near, n, own, label: ti.template()):
    """The first smooth point of each flank other than ``own``'s (another label) among
    near[:n], nearest first, up to OTHER_FLANKS; -1 in the slots left."""
    others = ti.Vector([-1] * OTHER_FLANKS, dt=ti.i32)
    filled = 0
    for m in range(n):
        t = near[m]
        new = label[t] != label[own]
        for slot in range(OTHER_FLANKS):
            if slot < filled:
                if label[others[slot]] == label[t]:
                    new = False
        if new and filled < OTHER_FLANKS:
            others[filled] = t
            filled += 1
    return others


@ti.kernel
def gap_flank_map(origin_x: ti.f64, origin_y: ti.f64, step: ti.f64, i0: ti.i32, j0: ti.i32,
                  label: ti.types.ndarray(dtype=ti.i32, ndim=1),
                  cell_xy: ti.types.ndarray(dtype=ti.f64, ndim=2),
                  cell_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
                  cell_point: ti.types.ndarray(dtype=ti.i32, ndim=1),
                  index_x: ti.f64, index_y: ti.f64, cell_size: ti.f64, nx: ti.i32, ny: ti.i32,
                  near_map: ti.types.ndarray(dtype=ti.i32, ndim=2),
                  covered: ti.types.ndarray(dtype=ti.i8, ndim=2),
                  out: ti.types.ndarray(dtype=ti.i32, ndim=3)):
    """out[i, j, :]: at a raster cell in or next to a kink's gap (it or one of its 8
    neighbours not ``covered``), the nearest smooth point of each other flank than its own
    nearest's (another label) among the GAP_NEIGHBOURS nearest its centre, nearest first, and
    -1 in the slots left; GAP_UNKNOWN in slot 0 at the other cells. A nose sample in a gap
    takes them instead of searching: the gaps are a few per cent of the raster, and every
    nose arc over a kink crosses them."""
    for i, j in near_map:
        for slot in ti.static(range(OTHER_FLANKS)):
            out[i, j, slot] = -1
        near_gap = False
        for di, dj in ti.static(ti.ndrange((-1, 2), (-1, 2))):
            if 0 <= i + di < covered.shape[0] and 0 <= j + dj < covered.shape[1]:
                if covered[i + di, j + dj] == 0:
                    near_gap = True
        own = near_map[i, j]
        if not near_gap or own < 0:
            out[i, j, 0] = GAP_UNKNOWN
        else:
            near, _d2, n = nearest_neighbours(
                origin_x + (j0 + j + 0.5) * step, origin_y + (i0 + i + 0.5) * step,
                GAP_NEIGHBOURS, cell_xy, cell_start, cell_point, index_x, index_y, cell_size,
                nx, ny)
            others = other_flanks(near, n, own, label)
            for slot in ti.static(range(OTHER_FLANKS)):
                out[i, j, slot] = others[slot]


@ti.func
def sample_flanks(x, y, gap, smooth_xyz: ti.template(), label: ti.template(),
                  cell_xy: ti.template(), cell_start: ti.template(), cell_point: ti.template(),
                  origin_x, origin_y, cell_size, nx, ny, map_x, map_y, map_step, map_i0,
                  map_j0, near_map: ti.template(), gap_map: ti.template()):
    """What lies under a nose sample at (x, y): the nearest smooth point of its raster cell
    (searched where the raster holds none), whether the sample lies in a kink's gap (farther
    than ``gap`` from that point) and there the other flanks' nearest smooth points (-1:
    none): the raster cell's (:func:`gap_flank_map`), or searched at the sample where the
    cell has none."""
    i = ti.cast(ti.floor((y - map_y) / map_step), ti.i32) - map_i0
    j = ti.cast(ti.floor((x - map_x) / map_step), ti.i32) - map_j0
    s = -1
    if 0 <= i < near_map.shape[0] and 0 <= j < near_map.shape[1]:
        s = near_map[i, j]
    mapped = s >= 0
    if not mapped:
        s, _d2 = nearest_one(x, y, cell_xy, cell_start, cell_point, origin_x, origin_y,
                             cell_size, nx, ny, 0)
    others = ti.Vector([-1] * OTHER_FLANKS, dt=ti.i32)
    in_gap = 0
    if (smooth_xyz[s, 0] - x) ** 2 + (smooth_xyz[s, 1] - y) ** 2 > gap * gap:
        in_gap = 1
        if mapped and gap_map[i, j, 0] != GAP_UNKNOWN:
            for slot in ti.static(range(OTHER_FLANKS)):
                others[slot] = gap_map[i, j, slot]
        else:
            near, _dn, n = nearest_neighbours(x, y, GAP_NEIGHBOURS, cell_xy, cell_start,
                                              cell_point, origin_x, origin_y, cell_size,
                                              nx, ny)
            others = other_flanks(near, n, s, label)
    return s, in_gap, others


@ti.func
def mapped_nearest(x, y, origin_x, origin_y, step, map_i0, map_j0, near_map: ti.template(),
                   cell_xy: ti.template(), cell_start: ti.template(), cell_point: ti.template(),
                   index_x, index_y, cell_size, nx, ny):
    """The smooth point nearest the raster cell of (x, y) (a search where the raster ends)
    and its squared distance to (x, y): within half a raster diagonal of the nearest."""
    i = ti.cast(ti.floor((y - origin_y) / step), ti.i32) - map_i0
    j = ti.cast(ti.floor((x - origin_x) / step), ti.i32) - map_j0
    s = -1
    if 0 <= i < near_map.shape[0] and 0 <= j < near_map.shape[1]:
        s = near_map[i, j]
    if s < 0:
        s, _d2 = nearest_one(x, y, cell_xy, cell_start, cell_point, index_x, index_y,
                             cell_size, nx, ny, 0)
    return s


@ti.func
def nearest_of_flanks(flanks, ridge, x, y, label: ti.template(), cell_xy: ti.template(),
                      cell_start: ti.template(), cell_point: ti.template(), origin_x, origin_y,
                      cell_size, nx, ny, map_x, map_y, map_step, map_i0, map_j0,
                      near_map: ti.template(), gap_map: ti.template()):
    """Each flank's smooth point nearest (x, y): at a ridge among the GAP_NEIGHBOURS nearest
    (those of its raster cell's centre where :func:`gap_flank_map` kept them; a flank
    without one keeps its point), else the raster's nearest where it is of the same flank."""
    closer = flanks
    i = ti.cast(ti.floor((y - map_y) / map_step), ti.i32) - map_i0
    j = ti.cast(ti.floor((x - map_x) / map_step), ti.i32) - map_j0
    kept = False
    if 0 <= i < near_map.shape[0] and 0 <= j < near_map.shape[1]:
        kept = near_map[i, j] >= 0 and gap_map[i, j, 0] != GAP_UNKNOWN
    if ridge != 0 and kept:
        for k in ti.static(range(FLANKS)):
            found = False
            for slot in ti.static(range(FLANKS)):
                t = near_map[i, j]
                if ti.static(slot > 0):
                    t = gap_map[i, j, slot - 1]
                if not found and t >= 0:
                    if label[t] == label[flanks[k]]:
                        closer[k] = t
                        found = True
    elif ridge != 0:
        near, _d2, n = nearest_neighbours(x, y, GAP_NEIGHBOURS, cell_xy, cell_start,
                                          cell_point, origin_x, origin_y, cell_size, nx, ny)
        for k in ti.static(range(FLANKS)):
            found = False
            for m in range(n):
                if not found and label[near[m]] == label[flanks[k]]:
                    closer[k] = near[m]
                    found = True
    else:
        s = mapped_nearest(x, y, map_x, map_y, map_step, map_i0, map_j0, near_map, cell_xy,
                           cell_start, cell_point, origin_x, origin_y, cell_size, nx, ny)
        if label[s] == label[flanks[0]]:
            closer = ti.Vector([s] * FLANKS)
    return closer

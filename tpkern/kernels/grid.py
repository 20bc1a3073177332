"""Quadratic-fit normals and fold flags of a height map's window, read off its node image.

A square lattice is an image of nodes (rows y, columns x; ``node_of`` gives the point at
each node, -1 where none): a gridded store's window, or a lattice found in memory. A node
whose 3 x 3 block is full takes the quadratic fit's fixed weights
(:func:`tpkern.kernels.quadratic.block_quadratic`) and its block as its 9 nearest; the rest
are left to the general fit (:func:`quadratic_slopes_at`), which the host side
(:mod:`tpkern.method.grid_fits`) runs over the few points around them. No cell index and no
search over the whole image; a tile's folds and records come from one sweep over its own
nodes (:func:`owned_pass`).
"""
import math

import taichi as ti

from .folds import fold_flag
from .hashgrid import INDEX_NONE, KMAX
from .offset import polar_angle
from .quadratic import block_points, block_quadratic, nearest_first, searched_slopes


@ti.func
def fit_node(q, s, c, r, node_of: ti.template(), point_xyz: ti.template(),
             reach: ti.template(), residual: ti.template(), stencil: ti.template(),
             normal: ti.template(), neighbour_index: ti.template()):
    """Row s of the outputs from point q at node (row r, column c): its stencil fit where
    its block is full (``stencil`` 1), else ``stencil`` 0, for the general fit. Returns 1
    where the stencil's normal is not finite."""
    bad = 0
    full, block = block_points(c, r, node_of)
    stencil[s] = 1 if full else 0
    if full:
        fx, fy, scale, rms = block_quadratic(block, point_xyz)
        residual[s] = rms
        reach[s] = scale
        length = ti.sqrt(fx * fx + fy * fy + 1.0)
        inverse = 1.0 / length  # one division, not three
        normal[s, 0] = -fx * inverse
        normal[s, 1] = -fy * inverse
        normal[s, 2] = inverse
        if not (length < ti.math.inf):  # NaN or inf
            bad = 1
        if neighbour_index.shape[1] > 0:
            order = nearest_first(block, point_xyz)
            for m in range(neighbour_index.shape[1]):
                neighbour_index[s, m] = order[m]
    return bad


@ti.kernel
def grid_quadratic_normals(point_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2),
                           node_of: ti.types.ndarray(dtype=ti.i32, ndim=2),
                           at: ti.types.ndarray(dtype=ti.i64, ndim=1),
                           rows: ti.types.ndarray(dtype=ti.i64, ndim=1),
                           reach: ti.types.ndarray(dtype=ti.f64, ndim=1),
                           residual: ti.types.ndarray(dtype=ti.f64, ndim=1),
                           stencil: ti.types.ndarray(dtype=ti.i32, ndim=1),
                           normal: ti.types.ndarray(dtype=ti.f64, ndim=2),
                           surface: ti.types.ndarray(dtype=ti.f64, ndim=2),
                           neighbour_index: ti.types.ndarray(dtype=ti.i32, ndim=2)) -> ti.i32:
    """Row s of each output for point rows[s] (``at``: each point's flat node): the normal
    (-f_x, -f_y, 1) / |.|, the farthest of the 9 and the RMS residual where its block is
    full (``stencil`` 1), and its first neighbour_index.shape[1] nearest in the search's
    order (a (1, 0) array keeps none); ``stencil`` 0 marks the rest, for the general fit.
    ``surface`` receives the points themselves unless it has no rows. Returns how many
    stencil normals are not finite.

    One kernel for every caller, whole images and chosen rows alike: fast math compiles
    the same function differently in two kernels (a last-bit difference), and a gridded
    cloud's fits should not depend on how many of them were asked for."""
    bad = 0
    nx = node_of.shape[1]
    for s in range(rows.shape[0]):
        q = ti.cast(rows[s], ti.i32)
        node = at[q]
        r = ti.cast(node // nx, ti.i32)
        c = ti.cast(node % nx, ti.i32)
        if surface.shape[0] > 0:
            for k in ti.static(range(3)):
                surface[s, k] = point_xyz[q, k]
        bad += fit_node(q, s, c, r, node_of, point_xyz, reach, residual, stencil, normal,
                        neighbour_index)
    return bad


@ti.kernel
def node_image(finite: ti.types.ndarray(dtype=ti.u8, ndim=2),
               row_start: ti.types.ndarray(dtype=ti.i64, ndim=1),
               node_of: ti.types.ndarray(dtype=ti.i32, ndim=2),
               at: ti.types.ndarray(dtype=ti.i64, ndim=1)):
    """node_of (the point at each node, -1: none) and at (each point's flat node) of the
    points that are the nonzero nodes of ``finite`` in row-major order (row_start: each
    row's first point), rows in parallel."""
    nx = finite.shape[1]
    for r in range(finite.shape[0]):
        s = row_start[r]
        for c in range(nx):
            if finite[r, c] != 0:
                node_of[r, c] = ti.cast(s, ti.i32)
                at[s] = ti.cast(r, ti.i64) * nx + c
                s += 1
            else:
                node_of[r, c] = -1


@ti.kernel
def mark_blocks(at: ti.types.ndarray(dtype=ti.i64, ndim=1), gather: ti.i32,
                marked: ti.types.ndarray(dtype=ti.i8, ndim=2)):
    """marked = 1 on the (2 gather + 1)^2 nodes around each flat node ``at``."""
    nx = marked.shape[1]
    for s in range(at.shape[0]):
        r = ti.cast(at[s] // nx, ti.i32)
        c = ti.cast(at[s] % nx, ti.i32)
        for i, j in ti.ndrange((ti.max(r - gather, 0), ti.min(r + gather + 1, marked.shape[0])),
                               (ti.max(c - gather, 0), ti.min(c + gather + 1, nx))):
            marked[i, j] = 1


@ti.kernel
def quadratic_slopes_at(point_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2), k: ti.i32,
                        cell_xy: ti.types.ndarray(dtype=ti.f64, ndim=2),
                        cell_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
                        cell_point: ti.types.ndarray(dtype=ti.i32, ndim=1),
                        origin_x: ti.f64, origin_y: ti.f64, cell_size: ti.f64,
                        nx: ti.i32, ny: ti.i32,
                        query: ti.types.ndarray(dtype=ti.i32, ndim=1),
                        normal: ti.types.ndarray(dtype=ti.f64, ndim=2),
                        reach: ti.types.ndarray(dtype=ti.f64, ndim=1),
                        residual: ti.types.ndarray(dtype=ti.f64, ndim=1),
                        twin: ti.types.ndarray(dtype=ti.i32, ndim=1),
                        neighbour_index: ti.types.ndarray(dtype=ti.i32, ndim=2)):
    """The general fit (:func:`tpkern.kernels.quadratic.searched_slopes`) of the points
    ``query`` only, row s of each output for query[s]: normal, k-th distance, RMS residual;
    ``twin`` and ``neighbour_index`` are the indexed points' own (as the search writes them)."""
    for s in range(query.shape[0]):
        q = query[s]
        fx, fy, scale, rms = searched_slopes(q, k, point_xyz, cell_xy, cell_start, cell_point,
                                             origin_x, origin_y, cell_size, nx, ny, twin,
                                             neighbour_index)
        residual[s] = rms
        reach[s] = scale
        length = ti.sqrt(fx * fx + fy * fy + 1.0)
        normal[s, 0] = -fx / length
        normal[s, 1] = -fy / length
        normal[s, 2] = 1.0 / length


@ti.func
def block_fold_flag(q, block, point_xyz: ti.template(), normal_xyz: ti.template(),
                    center_xyz: ti.template(), tool_radius, sin_rake, tear_ratio,
                    concave_rate, convex_rate):
    """:func:`tpkern.kernels.folds.fold_flag` of point q against its full 3 x 3 block,
    unrolled: the same tests on the same values, over nine fixed neighbours."""
    px = point_xyz[q, 0]
    py = point_xyz[q, 1]
    vx = center_xyz[q, 0]
    vy = center_xyz[q, 1]
    result = 0
    farthest = 0.0
    if not ti.math.isnan(vx):
        for t in ti.static(range(1, 9)):
            j = block[t]
            wx = point_xyz[j, 0] - px
            wy = point_xyz[j, 1] - py
            dx = center_xyz[j, 0] - vx
            dy = center_xyz[j, 1] - vy
            w2 = wx * wx + wy * wy
            farthest = ti.max(farthest, w2)
            if not ti.math.isnan(dx):
                if dx * wx + dy * wy < 0.0:
                    result |= 1
                if dx * dx + dy * dy > tear_ratio * tear_ratio * w2:
                    result |= 2
                turn = ((normal_xyz[j, 0] - normal_xyz[q, 0]) * wx
                        + (normal_xyz[j, 1] - normal_xyz[q, 1]) * wy)
                if turn < -concave_rate * w2 or turn > convex_rate * w2:
                    result |= 4
        slope = ti.sqrt(normal_xyz[q, 0] ** 2 + normal_xyz[q, 1] ** 2) / normal_xyz[q, 2]
        near = tool_radius * (ti.abs(sin_rake) + slope) + 2.0 * ti.sqrt(farthest)
        if px * px + py * py < near * near:
            result = 0
    return result


@ti.kernel
def fold_flags_rows(point_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2),
                    normal_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2),
                    center_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2),
                    rows: ti.types.ndarray(dtype=ti.i32, ndim=1),
                    listed: ti.types.ndarray(dtype=ti.i32, ndim=2),
                    tool_radius: ti.f64, sin_rake: ti.f64, tear_ratio: ti.f64,
                    concave_rate: ti.f64, convex_rate: ti.f64,
                    flags: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    """flags[rows[s]] (:func:`tpkern.kernels.folds.fold_flag`) against row s of ``listed``,
    its nearest in order."""
    for s in range(rows.shape[0]):
        q = rows[s]
        idx = ti.Vector([INDEX_NONE] * KMAX, dt=ti.i32)
        d2 = ti.Vector([ti.math.inf] * KMAX, dt=ti.f64)
        n = 0
        for m in range(listed.shape[1]):
            j = listed[s, m]
            if j != INDEX_NONE:  # a window of fewer points lists fewer (none is read)
                idx[n] = j
                ex = point_xyz[j, 0] - point_xyz[q, 0]
                ey = point_xyz[j, 1] - point_xyz[q, 1]
                d2[n] = ex * ex + ey * ey
                n += 1
        if n > 0:
            flags[q] = fold_flag(q, idx, d2, n, point_xyz, normal_xyz, center_xyz,
                                 tool_radius, sin_rake, tear_ratio, concave_rate, convex_rate)


@ti.func
def shift_cell(g, unit, side):
    """The shift box's cell of node g (a row or a column from a unit's start): a unit of
    ``unit`` nodes holds ceil(unit / side) cells of ``side`` nodes, the last maybe partial."""
    return (g // unit) * ((unit + side - 1) // side) + g % unit // side


EDGE_MARGIN = 1e-9  # rad: a center this far inside a sector's edges is in it, however rounded


@ti.func
def center_sector(vx, vy, rho, last, edges: ti.template(), sectors):
    """The sector of center (vx, vy) as :func:`tpkern.kernels.offset.sector_reach` finds it
    (atan2), or ``last`` without the atan2 where the center lies inside that sector's
    edges (unit vectors edges[k], edges[k + 1]) by EDGE_MARGIN: the row's previous center's
    sector, mostly its own. Sectors of pi or more take the atan2 always."""
    sector = -1
    if last >= 0 and sectors >= 4:  # nested: Taichi's `and` evaluates both sides
        inside_low = edges[last, 0] * vy - edges[last, 1] * vx
        inside_high = vx * edges[last + 1, 1] - vy * edges[last + 1, 0]
        if inside_low > EDGE_MARGIN * rho and inside_high > EDGE_MARGIN * rho:
            sector = last
    if sector < 0:
        sector = ti.min(ti.cast((polar_angle(vx, vy) + math.pi) / (2.0 * math.pi) * sectors,
                                ti.i32), sectors - 1)
    return sector


@ti.func
def center_records(px, py, vx, vy, sector_outer: ti.template(), edges: ti.template(),
                   last, shift_box: ti.template(), cr, cc):
    """A tool center (vx, vy) of point (px, py) joins its sector's outermost and its cell
    (cr, cc)'s shift box (an atomic only where it may change one); returns its shift
    squared, its radius if carried across the axis (else 0) and its sector (``last``: the
    row's previous center's, :func:`center_sector`)."""
    sectors = sector_outer.shape[0]
    dx = vx - px
    dy = vy - py
    rho = ti.sqrt(vx * vx + vy * vy)
    sector = center_sector(vx, vy, rho, last, edges, sectors)
    if rho > sector_outer[sector]:
        ti.atomic_max(sector_outer[sector], rho)
    if dx < shift_box[cr, cc, 0]:
        ti.atomic_min(shift_box[cr, cc, 0], dx)
    if dy < shift_box[cr, cc, 1]:
        ti.atomic_min(shift_box[cr, cc, 1], dy)
    if dx > shift_box[cr, cc, 2]:
        ti.atomic_max(shift_box[cr, cc, 2], dx)
    if dy > shift_box[cr, cc, 3]:
        ti.atomic_max(shift_box[cr, cc, 3], dy)
    return dx * dx + dy * dy, rho if vx * px + vy * py < 0.0 else 0.0, sector


@ti.kernel
def owned_pass(point_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2),
               normal_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2),
               center_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2),
               node_of: ti.types.ndarray(dtype=ti.i32, ndim=2),
               reach: ti.types.ndarray(dtype=ti.f64, ndim=1),
               listed_row: ti.types.ndarray(dtype=ti.i32, ndim=1),
               fold: ti.types.ndarray(dtype=ti.i32, ndim=1),
               rule: ti.types.ndarray(dtype=ti.f64, ndim=1),
               fit_flags: ti.types.ndarray(dtype=ti.i32, ndim=1),
               own: ti.types.ndarray(dtype=ti.i32, ndim=1),
               open_side: ti.types.ndarray(dtype=ti.f64, ndim=1),
               cells: ti.types.ndarray(dtype=ti.i32, ndim=1),
               bits: ti.types.ndarray(dtype=ti.i8, ndim=2),
               sector_outer: ti.types.ndarray(dtype=ti.f64, ndim=1),
               sector_edges: ti.types.ndarray(dtype=ti.f64, ndim=2),
               shift_box: ti.types.ndarray(dtype=ti.f64, ndim=3),
               found: ti.types.ndarray(dtype=ti.f64, ndim=1),
               first: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    """Everything pass 1 keeps of a tile's own points (window rows own[0]:own[1], columns
    own[2]:own[3]) in one sweep: fold bits in the block image ``bits`` (the folds' test,
    :func:`block_fold_flag` with ``rule``, where a fit took its block, or'd with ``fold``:
    the listed points' flags, rough << 3); the largest shift squared, the box, the farthest
    center carried across the axis (found[0], found[1:5], found[5]); each sector's
    outermost center (``sector_edges``: :func:`center_sector`); each cell's shift box (min
    dx, min dy, max dx, max dy; cells[0] nodes a side, cells[1:3] a unit's rows and columns:
    a unit holds whole cells); what is wrong: found[6] the most a fit's reach passes the
    window's open edge (``open_side``: x lo, y lo, x hi, y hi, +-inf where closed), found[7]
    how many do, first[0] the first, first[1] the first point with fit flags, first[2] their
    OR; found[8] the farthest any fit reached."""
    side = cells[0]
    for r in range(own[0], own[1]):  # rows in parallel, each reduced in its own variables
        shift2, x_lo, y_lo, x_hi, y_hi, across = 0.0, ti.math.inf, ti.math.inf, -ti.math.inf, \
            -ti.math.inf, 0.0
        past, short, farthest = -ti.math.inf, 0.0, 0.0
        first_short, first_flag, any_flag = INDEX_NONE, INDEX_NONE, 0
        gr = r - own[0]  # the row in the tile's block
        cr = shift_cell(gr, cells[1], side)
        last = -1  # the sector of the row's previous center
        for c in range(own[2], own[3]):
            q = node_of[r, c]
            if q >= 0:
                px = point_xyz[q, 0]
                py = point_xyz[q, 1]
                flag = fold[q]
                if listed_row[q] < 0:  # its block: the folds' test here (the rest: listed)
                    _full, block = block_points(c, r, node_of)
                    flag |= block_fold_flag(q, block, point_xyz, normal_xyz, center_xyz,
                                            rule[0], rule[1], rule[2], rule[3], rule[4])
                bits[gr, c - own[2]] = ti.cast(flag, ti.i8)
                x_lo, y_lo = ti.min(x_lo, px), ti.min(y_lo, py)
                x_hi, y_hi = ti.max(x_hi, px), ti.max(y_hi, py)
                room = ti.min(ti.min(px - open_side[0], py - open_side[1]),
                              ti.min(open_side[2] - px, open_side[3] - py))
                farthest = ti.max(farthest, reach[q])
                if reach[q] >= room:
                    past = ti.max(past, reach[q] - room)
                    short += 1.0
                    first_short = ti.min(first_short, q)
                if fit_flags[q] != 0:
                    first_flag = ti.min(first_flag, q)
                    any_flag |= fit_flags[q]
                if not ti.math.isnan(center_xyz[q, 0]):
                    cc = shift_cell(c - own[2], cells[2], side)
                    shift, rho, last = center_records(
                        px, py, center_xyz[q, 0], center_xyz[q, 1], sector_outer,
                        sector_edges, last, shift_box, cr, cc)
                    shift2 = ti.max(shift2, shift)
                    across = ti.max(across, rho)
        ti.atomic_max(found[0], shift2)
        ti.atomic_min(found[1], x_lo)
        ti.atomic_min(found[2], y_lo)
        ti.atomic_max(found[3], x_hi)
        ti.atomic_max(found[4], y_hi)
        ti.atomic_max(found[5], across)
        ti.atomic_max(found[6], past)
        ti.atomic_add(found[7], short)
        ti.atomic_max(found[8], farthest)
        ti.atomic_min(first[0], first_short)
        ti.atomic_min(first[1], first_flag)
        ti.atomic_or(first[2], any_flag)


@ti.func
def marked_span(lo, hi, origin, side, count):
    """The marked cells' indices [first, last] a span [lo, hi] meets (clipped to count)."""
    first = ti.cast(ti.floor((lo - origin) / side), ti.i32)
    last = ti.cast(ti.floor((hi - origin) / side), ti.i32)
    return ti.max(first, 0), ti.min(last, count - 1), last - first


@ti.kernel
def wanted_nodes(node_of: ti.types.ndarray(dtype=ti.i32, ndim=2),
                 xs: ti.types.ndarray(dtype=ti.f64, ndim=1),
                 ys: ti.types.ndarray(dtype=ti.f64, ndim=1),
                 cells: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 shift_box: ti.types.ndarray(dtype=ti.f64, ndim=3),
                 marked: ti.types.ndarray(dtype=ti.i8, ndim=2),
                 mark_x0: ti.f64, mark_y0: ti.f64, mark_side: ti.f64,
                 wanted: ti.types.ndarray(dtype=ti.i8, ndim=1)):
    """wanted[q] = 1 for the nodes whose tool center may lie in a ``marked`` cell (side
    ``mark_side`` from (mark_x0, mark_y0)): its node (xs[column], ys[row], the points' own
    x and y) plus its cell's shift box meets a marked cell, or spans 8 or more of them a side
    (cells[0] <= 16 nodes a side, cells[1:3] a unit's rows and columns, cells[3:5] the
    window's first row and column after the first unit of ``shift_box``). A cell without a
    center (NaN) wants none of its nodes. Each row's and each column's span of marked cells
    is found once a cell, not once a node."""
    side = cells[0]
    per_row = (cells[1] + side - 1) // side
    per_column = (cells[2] + side - 1) // side
    for cr, cc in ti.ndrange(shift_box.shape[0], shift_box.shape[1]):
        if not ti.math.isnan(shift_box[cr, cc, 0]):
            ra = (cr // per_row) * cells[1] + (cr % per_row) * side - cells[3]
            rb = ti.min(ti.min(ra + side, (cr // per_row + 1) * cells[1] - cells[3]),
                        node_of.shape[0])
            ca = (cc // per_column) * cells[2] + (cc % per_column) * side - cells[4]
            cb = ti.min(ti.min(ca + side, (cc // per_column + 1) * cells[2] - cells[4]),
                        node_of.shape[1])
            ra = ti.max(ra, 0)
            ca = ti.max(ca, 0)
            i0 = ti.Vector.zero(ti.i32, 16)
            i1 = ti.Vector.zero(ti.i32, 16)
            wide = ti.Vector.zero(ti.i32, 16)
            for c in range(ca, cb):  # each column's span of marked cells, in x
                i0[c - ca], i1[c - ca], span = marked_span(
                    xs[c] + shift_box[cr, cc, 0], xs[c] + shift_box[cr, cc, 2], mark_x0,
                    mark_side, marked.shape[1])
                wide[c - ca] = 1 if span >= 8 else 0
            for r in range(ra, rb):
                j0, j1, span = marked_span(ys[r] + shift_box[cr, cc, 1],
                                           ys[r] + shift_box[cr, cc, 3], mark_y0, mark_side,
                                           marked.shape[0])
                for c in range(ca, cb):
                    q = node_of[r, c]
                    if q >= 0:
                        hit = span >= 8 or wide[c - ca] != 0
                        for j in range(j0, j1 + 1):
                            for i in range(i0[c - ca], i1[c - ca] + 1):
                                if marked[j, i] != 0:
                                    hit = True
                        if hit:
                            wanted[q] = ti.i8(1)

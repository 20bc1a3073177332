"""The no-gouge envelope of a tiled run, where pass 1 found folds, tears or kinks.

The in-memory envelope (:class:`tpkern.pipeline.memory.Envelopes`) takes three things from
the whole cloud: the residual that tells a smooth fit from one that straddles a kink (an order
statistic of every point's fit residual), the steepest chord, and the flanks (connected parts
of a raster of cells near smooth points). A tiled run finds each of them exactly, in two more
passes over its tiles:

- **flanks** (:func:`flanks_task`): every point's fit residual, stored, and the tile's steepest
  chord; the threshold is then the same order statistic, counted out of the stored residuals
  (:func:`order_statistic`);
- **labels** (:func:`labels_task`): each window's part of the raster, its flanks labelled
  over the cells whose coverage the window decides (farther than ``trust`` from its open
  sides); the parts of overlapping windows are joined through the cells they share
  (:func:`join_labels`), and the cloud's labels written as one raster.

Then each heights tile computes the envelope of its spiral points near a mark over its own
window (:class:`TileEnvelope`), as the whole cloud gives it: same fits, same raster, same
labels (up to their numbering, which the kernel only compares).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..io.chunked import Tile
from ..method.envelope import (
    KINDS,
    Envelope,
    FlankFits,
    FlankScale,
    envelope_heights,
    flank_jets,
    noise_rank,
    noise_threshold,
    row_reach,
    rows_near,
)
from ..method.neighbours import build_cell_index
from ..types import Tool
from .schedulers import KERNEL_LOCK

TRUST_SPACINGS = 12.0   # a window decides the raster's coverage this far inside its open sides
LABEL_HALO_SPACINGS = 24.0  # the labels pass's halo
MARGIN_SPACINGS = 16.0  # the envelope's halo beyond twice the rows' reach
STATE_NEAR, STATE_TAKEN = 1, 2  # a spiral point near a mark; one whose height it gives


def envelope_halo(tool: Tool, spacing: float) -> float:
    """A heights tile's envelope window: a row's marks lie within twice the reach (its cell
    and the next), and the fits of those marks and of every nose sample inside the margin."""
    return 2.0 * row_reach(tool, spacing) + MARGIN_SPACINGS * spacing


def order_statistic(blocks, rank: int, rule) -> float:
    """``rule`` of the ``rank``-th smallest (from 0) of the non-negative values that
    ``blocks()`` yields, block by block: a radix selection on the bits of the doubles (their
    order as unsigned integers is theirs), 16 bits a round, stopping early once every value
    the round leaves gives the same rule (``rule`` must not decrease)."""
    prefix, known, left = np.uint64(0), 0, rank
    for shift in (48, 32, 16, 0):
        counts = np.zeros(1 << 16, dtype=np.int64)
        for block in blocks():
            bits = np.ascontiguousarray(block, dtype=np.float64).ravel().view(np.uint64)
            if known:
                bits = bits[(bits >> np.uint64(shift + 16)) == (prefix >> np.uint64(shift + 16))]
            counts += np.bincount(((bits >> np.uint64(shift)) & np.uint64(0xFFFF)).astype(
                np.int64), minlength=1 << 16)
        below = np.cumsum(counts)
        digit = int(np.searchsorted(below, left, side="right"))
        left -= int(below[digit - 1]) if digit else 0
        prefix |= np.uint64(digit) << np.uint64(shift)
        known += 16
        low = float(np.array([prefix], dtype=np.uint64).view(np.float64)[0])
        top = prefix | np.uint64((1 << shift) - 1)
        high = float(np.array([top], dtype=np.uint64).view(np.float64)[0])
        if rule(low) == rule(high):
            return rule(low)
    return rule(low)


def raster_part(scale: FlankScale, window, inset: float = 0.0) -> tuple[int, int, int, int]:
    """The cells (i0, i1, j0, j1) of the cloud's raster that meet a window, ``inset`` mm in
    from its open sides (the sides where the cloud goes on; the others reach the raster's
    end): every point of the window lies in one of them."""
    x0, y0, rows, cols = scale.raster_cells()
    step = scale.step
    limits = []
    for axis, origin, count in ((1, y0, rows), (0, x0, cols)):
        lo, hi = window.open_lo[axis], window.open_hi[axis]
        first = 0 if not np.isfinite(lo) else int(np.floor((lo + inset - origin) / step))
        last = count if not np.isfinite(hi) else int(np.floor((hi - inset - origin) / step)) + 1
        limits += [min(max(first, 0), count), min(max(last, 0), count)]
    return limits[0], limits[1], limits[2], limits[3]


def flanks_task(job, tile: Tile) -> dict:
    """Pass F for one tile: its own points' fit residuals (stored) and steepest chord."""
    from .work import job_cloud
    from .work import start_worker as _init
    from .work import work_group as _work_group

    _init(job)
    cloud = job_cloud(job)
    window = cloud.window(tile, job.halo_normals)
    stats = {"steepest": 0.0}
    residual = np.empty(0)
    if window.owned.any():
        with KERNEL_LOCK:
            _, residual, chord = flank_jets(window.points, build_cell_index(window.points))
        residual, chord = residual[window.owned], chord[window.owned]
        stats["steepest"] = float(chord.max())
    cloud.write_points(_work_group(job), "flank_residual", tile, window, residual)
    return stats


def flank_scale(cloud, work, used: int) -> FlankScale:
    """The whole cloud's FlankScale from the flanks pass: as :meth:`FlankScale.of` finds it."""
    lo, hi = work.cloud_box()
    threshold = order_statistic(lambda: cloud.finite_values(work.group, "flank_residual"),
                                noise_rank(used), noise_threshold)
    return FlankScale(threshold, work.cloud_spacing(used), float(work.whole("steepest").max()),
                      (*lo.tolist(), *hi.tolist()))


def labels_task(job, scale: FlankScale, tile: Tile) -> dict:
    """Pass L for one tile: the flanks of its window's trusted raster cells (stored, 0:
    uncovered), and the labels that hold one of its own smooth points."""
    from scipy import ndimage

    from .work import job_cloud
    from .work import start_worker as _init
    from .work import work_group as _work_group

    _init(job)
    cloud = job_cloud(job)
    window = cloud.window(tile, LABEL_HALO_SPACINGS * scale.spacing)
    cells = raster_part(scale, window)
    trusted = raster_part(scale, window, TRUST_SPACINGS * scale.spacing)
    parts, count = np.zeros((0, 0), dtype=np.int32), 0
    held = np.zeros(0, dtype=np.int32)
    if window.points.shape[0]:  # a tile in a corner outside the part may see nothing
        with KERNEL_LOCK:
            fits = FlankFits.of(window.points, scale=scale, cells=cells,
                                labels_of=lambda i, j: np.zeros(i.shape, dtype=np.int32))
        ti0, ti1, tj0, tj1 = (a - b for a, b in zip(trusted, (cells[0],) * 2 + (cells[2],) * 2))
        parts, count = ndimage.label(fits.covered[ti0:ti1, tj0:tj1])
        own = window.owned[fits.points[:, 3].astype(np.int64)]
        i, j = scale.cells_of(fits.points[own])
        held = np.unique(parts[i - trusted[0], j - trusted[2]])
    group = _work_group(job)
    name = f"flank_parts/{tile.number}"
    group.create_array(name, shape=parts.shape, dtype="int32",
                       chunks=tuple(max(n, 1) for n in parts.shape), fill_value=0,
                       overwrite=True)
    if parts.size:
        group[name][...] = parts.astype(np.int32)
    group[name].attrs["cells"] = list(map(int, trusted)) if parts.size else [0, 0, 0, 0]
    group.create_array(f"{name}_held", shape=(held.size,), dtype="int32",
                       chunks=(max(held.size, 1),), fill_value=0, overwrite=True)
    if held.size:
        group[f"{name}_held"][...] = held.astype(np.int32)
    return {"label_count": int(count)}


def join_labels(work, tiles, scale: FlankScale) -> int:
    """The cloud's flanks: the tiles' labels joined through the cells two tiles' trusted
    parts share (connected components), written to the raster ``flank_label`` (0: no flank);
    returns how many flanks hold a smooth point."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    group = work.group
    parts = {}
    for t in tiles:
        raster = group[f"flank_parts/{t.number}"]
        parts[t.number] = (raster, raster.attrs["cells"])
    counts = work.whole("label_count")
    first = {}
    total = 0
    for number in sorted(parts):
        first[number] = total
        total += int(counts[number])
    pairs = []
    numbers = sorted(parts)
    for a_pos, a in enumerate(numbers):
        for b in numbers[a_pos + 1:]:
            (ra, ca), (rb, cb) = parts[a], parts[b]
            i0, i1 = max(ca[0], cb[0]), min(ca[1], cb[1])
            j0, j1 = max(ca[2], cb[2]), min(ca[3], cb[3])
            if i0 >= i1 or j0 >= j1:
                continue
            la = np.asarray(ra[i0 - ca[0]:i1 - ca[0], j0 - ca[2]:j1 - ca[2]])
            lb = np.asarray(rb[i0 - cb[0]:i1 - cb[0], j0 - cb[2]:j1 - cb[2]])
            both = (la > 0) & (lb > 0)
            if both.any():
                pairs.append(np.unique(np.column_stack([first[a] + la[both] - 1,
                                                        first[b] + lb[both] - 1]), axis=0))
    edges = np.concatenate(pairs) if pairs else np.zeros((0, 2), dtype=np.int64)
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])),
                       shape=(max(total, 1), max(total, 1)))
    _, component = connected_components(graph, directed=False)
    _, _, rows, cols = scale.raster_cells()
    if "flank_label" not in group:
        group.create_array("flank_label", shape=(rows, cols), dtype="int32",
                           chunks=(min(rows, 1024), min(cols, 1024)), fill_value=0)
    held = []
    for number in numbers:
        raster, (i0, i1, j0, j1) = parts[number]
        if i0 >= i1 or j0 >= j1:
            continue
        local = np.asarray(raster[...])
        labelled = np.zeros(local.shape, dtype=np.int32)
        covered = local > 0
        labelled[covered] = component[first[number] + local[covered] - 1] + 1
        group["flank_label"][i0:i1, j0:j1] = labelled
        mine = np.asarray(group[f"flank_parts/{number}_held"][...])
        held.append(component[first[number] + mine[mine > 0] - 1])
    return int(np.unique(np.concatenate(held)).size) if held else 0


@dataclass
class TileFlanks:
    """A heights tile's flank fits over its window, with the cloud's scale and labels, and
    its marks (points that fold, tear, are rough or whose fit straddles a kink)."""

    fits: FlankFits
    marks: np.ndarray
    scale: FlankScale
    tool: Tool

    @classmethod
    def of(cls, cloud, group, scale: FlankScale, tile: Tile, tool: Tool) -> "TileFlanks":
        window = cloud.window(tile, envelope_halo(tool, scale.spacing))
        cells = raster_part(scale, window)
        i0, i1, j0, j1 = cells
        labels = np.asarray(group["flank_label"][i0:i1, j0:j1])
        bits = cloud.read_points(group, "fold_bits", window)[:, 0]
        with KERNEL_LOCK:
            fits = FlankFits.of(window.points, scale=scale, cells=cells,
                                labels_of=lambda i, j: labels[i - i0, j - j0])
        return cls(fits, window.points[(bits != 0) | ~fits.smooth], scale, tool)

    def envelope(self, xy: np.ndarray) -> "TileEnvelope":
        """The envelope at the spiral points ``xy`` (the tile's) near a mark."""
        rows = rows_near(xy, self.marks, row_reach(self.tool, self.scale.spacing))
        with KERNEL_LOCK:
            env = envelope_heights(self.fits, xy[rows], self.tool, spacing=self.scale.spacing)
        return TileEnvelope(rows, env, env.kinked > 0)


@dataclass
class TileEnvelope:
    """The envelope at a batch of spiral points near a mark, and how it combines with the
    interpolation there (as :class:`tpkern.pipeline.memory.Envelopes`)."""

    rows: np.ndarray     # the batch's spiral points near a mark (indices into it)
    env: Envelope        # their envelope heights, contacts and kinds
    taken: np.ndarray    # which of them take the envelope's height

    def apply(self, values: np.ndarray, sources: np.ndarray, folded: np.ndarray) -> None:
        """Its heights, in place, where the arc sees two flanks and where the interpolation
        leaned on tool centers that cross or tear (``sources``: theirs, ``folded``: which
        centers)."""
        self.taken |= folded[sources[self.rows]].any(axis=1)
        values[self.rows[self.taken], 0] = self.env.z[self.taken]
        values[self.rows[self.taken], 1:] = self.env.contact[self.taken]

    def records(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per row near a mark: its state, the envelope's (z, cx, cy, cz) and contact kind."""
        state = np.where(self.taken, STATE_TAKEN, STATE_NEAR).astype(np.int8)
        values = np.column_stack([self.env.z, self.env.contact])
        return state, values, self.env.kind.astype(np.int8)


def envelope_stats(work, flanks: int) -> dict:
    """The envelope's part of a run's fold statistics (as in memory)."""
    state = work.whole("env_state")
    taken = state == STATE_TAKEN
    kinds = np.bincount(work.whole("env_kind")[taken], minlength=len(KINDS))
    return {"envelope_points": int(taken.sum()), "flanks": flanks,
            **{f"{kind}_contacts": int(n) for kind, n in zip(KINDS, kinds)}}


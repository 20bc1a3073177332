"""NumPy twins of the envelope's kernels (:mod:`tpkern.kernels.envelope`): the flank fits by
numpy.linalg.lstsq and the nose's envelope over them, one query at a time. Written for
clarity, not speed; they share no code with the kernels."""
from __future__ import annotations

import numpy as np

from ..types import Tool

CUBIC_POWERS = ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2), (3, 0), (2, 1), (1, 2), (0, 3))


def flank_jets_numpy(points: np.ndarray, neighbours: np.ndarray):
    """Twin of :func:`tpkern.kernels.envelope.flank_fits.flank_jets`, given each point's k nearest
    (itself first): the cubic least-squares fit of z - z_i in (dx, dy) by numpy.linalg.lstsq
    (coefficients in mm, in CUBIC_POWERS order), its RMS residual and the steepest chord."""
    jets = np.empty((len(points), len(CUBIC_POWERS)))
    residual, chord = np.empty(len(points)), np.empty(len(points))
    for i, near in enumerate(neighbours):
        d = points[near] - points[i]
        dist = np.hypot(d[:, 0], d[:, 1])
        scale = dist.max()
        design = np.column_stack([(d[:, 0] / scale) ** a * (d[:, 1] / scale) ** b
                                  for a, b in CUBIC_POWERS])
        coef, *_ = np.linalg.lstsq(design, d[:, 2], rcond=None)
        residual[i] = np.sqrt(np.mean((design @ coef - d[:, 2]) ** 2))
        jets[i] = coef / scale ** np.array([a + b for a, b in CUBIC_POWERS])
        chord[i] = (np.abs(d[1:, 2]) / dist[1:]).max()
    return jets, residual, chord


class _EnvelopeTwin:
    """Twin of :func:`tpkern.kernels.envelope.heights.envelope_heights` for one query at a time:
    the same samples, flanks, kink rules and refinements, written out in NumPy (neighbour
    searches by brute force, ties by index)."""

    def __init__(self, fits, tool, samples, first, last, gap, tol, steps, first_steps=10,
                 crossing_steps=4, gap_neighbours=16, raw_neighbours=4, other_flanks=3):
        self.f, self.r = fits, tool.radius
        self.beta = np.radians(tool.rake_angle)
        self.samples, self.first, self.last = samples, first, last
        self.gap, self.tol, self.steps, self.first_steps = gap, tol, steps, first_steps
        self.crossing_steps = crossing_steps
        self.k_gap, self.k_raw, self.others = gap_neighbours, raw_neighbours, other_flanks
        self.dphi = np.pi / (samples - 1)

    def fit(self, s, x, y):
        p, c = self.f.points[s], self.f.jets[int(self.f.points[s, 3])]
        dx, dy = x - p[0], y - p[1]
        return p[2] + sum(k * dx ** a * dy ** b for k, (a, b) in zip(c, CUBIC_POWERS))

    def nearest(self, pts, x, y, k):
        d2 = (pts[:, 0] - x) ** 2 + (pts[:, 1] - y) ** 2
        return np.lexsort((np.arange(len(pts)), d2))[:k]

    def mapped(self, x, y):
        x0, y0, step, i0, j0, near = self.f.near_map
        i = int(np.floor((y - y0) / step)) - i0
        j = int(np.floor((x - x0) / step)) - j0
        if 0 <= i < near.shape[0] and 0 <= j < near.shape[1] and near[i, j] >= 0:
            return int(near[i, j])
        return int(self.nearest(self.f.points, x, y, 1)[0])

    def cell_flanks(self, x, y):
        """The flanks kept for the raster cell of (x, y) where it lies in or next to a gap
        (it or one of its 8 neighbours not covered): the cell's nearest smooth point and,
        for each other flank, its nearest among the k_gap nearest the cell's centre; None
        where the cell keeps none."""
        x0, y0, step, i0, j0, near = self.f.near_map
        i = int(np.floor((y - y0) / step)) - i0
        j = int(np.floor((x - x0) / step)) - j0
        if not (0 <= i < near.shape[0] and 0 <= j < near.shape[1]) or near[i, j] < 0:
            return None
        block = self.f.covered[max(i - 1, 0):i + 2, max(j - 1, 0):j + 2]
        if block.all():
            return None
        centre = (x0 + (j0 + j + 0.5) * step, y0 + (i0 + i + 0.5) * step)
        flanks = [int(near[i, j])]
        for t in self.nearest(self.f.points, *centre, self.k_gap):
            self.add(flanks, int(t))
        return flanks

    def frame(self, p):
        t = np.arctan2(p[1], p[0]) if (p[0] != 0.0 or p[1] != 0.0) else 0.0
        u = np.array([np.cos(t), np.sin(t)])
        return u, np.sin(self.beta) * np.array([-np.sin(t), np.cos(t)])

    def g(self, p, u, e, flanks, ridge, phi):
        x, y = p + self.r * (np.cos(phi) * u + np.sin(phi) * e)
        heights = [self.fit(s, x, y) for s in (flanks if ridge else flanks[:1])]
        return min(heights) - self.r * np.sin(phi) * np.cos(self.beta)

    def golden(self, p, u, e, flanks, ridge, lo, hi, steps):
        ratio = (np.sqrt(5.0) - 1.0) / 2.0
        a, b = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
        ga, gb = self.g(p, u, e, flanks, ridge, a), self.g(p, u, e, flanks, ridge, b)
        for _ in range(steps):
            if ga > gb:
                hi, b, gb = b, a, ga
                a = hi - ratio * (hi - lo)
                ga = self.g(p, u, e, flanks, ridge, a)
            else:
                lo, a, ga = a, b, gb
                b = lo + ratio * (hi - lo)
                gb = self.g(p, u, e, flanks, ridge, b)
        phi = 0.5 * (lo + hi)
        return phi, self.g(p, u, e, flanks, ridge, phi), lo, hi

    def lowest(self, flanks, x, y):
        heights = [self.fit(s, x, y) for s in flanks]
        return flanks[int(np.argmin(heights))]

    def polish(self, p, u, e, flanks, ridge, phi, g, lo, hi, left, right):
        """The kernel's ``polished``: a ridge's corner by the Illinois method, an end."""
        at = lambda t: p + self.r * (np.cos(t) * u + np.sin(t) * e)  # noqa: E731
        tries = [t for t, touches in ((lo, left == lo), (hi, right == hi)) if touches]
        if ridge:
            a, b = self.lowest(flanks, *at(left)), self.lowest(flanks, *at(right))
            if a != b:
                d = lambda t: self.fit(a, *at(t)) - self.fit(b, *at(t))  # noqa: E731
                da, db, t, side = d(left), d(right), 0.5 * (left + right), 0
                for _ in range(self.crossing_steps):
                    t = (left * db - right * da) / (db - da) if db != da else 0.5 * (left + right)
                    dt = d(t)
                    if dt * db > 0:
                        right, db = t, dt
                        da, side = (da * 0.5 if side == 1 else da), 1
                    else:
                        left, da = t, dt
                        db, side = (db * 0.5 if side == -1 else db), -1
                tries.insert(0, t)
        for t in tries:
            gt = self.g(p, u, e, flanks, ridge, t)
            if gt > g:
                phi, g = t, gt
        return phi, g

    def kink(self, a, b):
        pa, pb = self.f.points[a], self.f.points[b]
        above_b = self.fit(a, pb[0], pb[1]) - pb[2]
        above_a = self.fit(b, pa[0], pa[1]) - pa[2]
        return "ridge" if above_a > 0 and above_b > 0 else (
            "valley" if above_a < 0 and above_b < 0 else "step")

    def side(self, flanks, x, y):
        raw = self.f.cloud.points
        sides = {int(np.argmin([abs(raw[w, 2] - self.fit(s, raw[w, 0], raw[w, 1]))
                                for s in flanks])) for w in self.nearest(raw, x, y, self.k_raw)}
        return sides.pop() if len(sides) == 1 else -1

    def __call__(self, p):
        label, pts, r, dphi = self.f.labels, self.f.points, self.r, self.dphi
        u, e = self.frame(p)
        span = range(self.first, self.last + 1)
        phis = -np.pi + np.arange(self.samples) * dphi
        arc = {j: p + r * (np.cos(phis[j]) * u + np.sin(phis[j]) * e) for j in span}
        flanks, in_gap = {}, {}
        for j in span:
            s = self.mapped(*arc[j])
            flanks[j] = [s]
            in_gap[j] = np.hypot(*(pts[s, :2] - arc[j])) > self.gap
            if in_gap[j]:
                kept = self.cell_flanks(*arc[j])
                if kept is not None:
                    flanks[j] = kept
                else:
                    for t in self.nearest(pts, arc[j][0], arc[j][1], self.k_gap):
                        self.add(flanks[j], int(t))
        kinked = sum(len(flanks[j]) > 1 for j in span)
        for j in span:
            if in_gap[j]:
                for n in (j - 1, j + 1):
                    if n in flanks:
                        for t in list(flanks[n]):
                            self.add(flanks[j], t)
        best = [None, None]  # (g, phi, flanks, lo, hi, ridge, kind)
        for j in span:
            half = dphi if in_gap[j] else min(dphi, self.gap / r)
            lo, hi = max(phis[j] - half, -np.pi), min(phis[j] + half, 0.0)
            fl = flanks[j]
            if len(fl) == 1:
                self.keep(best, (self.g(p, u, e, fl, False, phis[j]), phis[j], fl, lo, hi,
                                 False, 0))
                continue
            kinds = [self.kink(fl[a], fl[b]) for a in range(len(fl))
                     for b in range(a + 1, len(fl))]
            if all(k == "ridge" for k in kinds):
                self.keep(best, (self.g(p, u, e, fl, True, phis[j]), phis[j], fl, lo, hi,
                                 True, 1))
                continue
            step = "step" in kinds
            only = self.side(fl, *arc[j]) if step else -1
            for k, s in enumerate(fl):
                if only < 0 or only == k:
                    self.keep(best, (self.g(p, u, e, [s], False, phis[j]), phis[j], [s], lo,
                                     hi, False, 2 if step else 0))
        results: list = []
        for c in best:
            if c is None:
                continue
            _, phi, fl, lo, hi, ridge, kind = c
            for attempt in range(2):
                phi, g, left, right = self.golden(p, u, e, fl, ridge, lo, hi, self.first_steps
                                                  if attempt == 0 else self.steps)
                if attempt == 1:
                    phi, g = self.polish(p, u, e, fl, ridge, phi, g, lo, hi, left, right)
                x, y = p + r * (np.cos(phi) * u + np.sin(phi) * e)
                if attempt == 0:
                    fl = self.closer(fl, ridge, x, y)
                    lo, hi = max(phi - 0.5 * dphi, lo), min(phi + 0.5 * dphi, hi)
            s = fl[0]
            if ridge:
                z = sorted((self.fit(t, x, y), t) for t in fl)
                s = z[0][1]
                if len(z) > 1 and z[1][0] - z[0][0] > self.tol:
                    kind = 0
            results.append((g, phi, s, kind))
        results.sort(key=lambda item: -item[0])
        g, phi, s, kind = results[0]
        x, y = p + r * (np.cos(phi) * u + np.sin(phi) * e)
        second = (np.nan, np.nan, np.nan)
        if len(results) > 1:
            g2, phi2, s2, _ = results[1]
            if kind == 0 and g - g2 <= self.tol and label[s2] != label[s]:
                kind = 3
                x2, y2 = p + r * (np.cos(phi2) * u + np.sin(phi2) * e)
                second = (x2, y2, self.fit(s2, x2, y2))
        return g, (x, y, self.fit(s, x, y)), kind, second, kinked

    def add(self, flanks, t):
        if len(flanks) <= self.others and all(self.f.labels[t] != self.f.labels[s]
                                               for s in flanks):
            flanks.append(t)

    def keep(self, best, c):
        label = self.f.labels
        if best[0] is None or label[c[2][0]] == label[best[0][2][0]]:
            if best[0] is None or c[0] > best[0][0]:
                best[0] = c
        elif c[0] > best[0][0]:
            best[1], best[0] = best[0], c
        elif best[1] is None or c[0] > best[1][0]:
            best[1] = c

    def closer(self, flanks, ridge, x, y):
        label = self.f.labels
        if ridge:
            near = self.cell_flanks(x, y)
            if near is None:
                near = self.nearest(self.f.points, x, y, self.k_gap)
            return [next((int(m) for m in near if label[m] == label[s]), s) for s in flanks]
        s = self.mapped(x, y)
        return [s] if label[s] == label[flanks[0]] else flanks


def envelope_heights_numpy(fits, query_xy: np.ndarray, tool: Tool):
    """Twin of :func:`tpkern.method.envelope.envelope_heights` (see :class:`_EnvelopeTwin`):
    heights, contacts (M, 3), kinds, second contacts (M, 3) and kinked-sample counts."""
    from ..kernels.envelope.corners import CROSSING_STEPS
    from ..kernels.envelope.heights import FIRST_GOLDEN_STEPS
    from ..method import envelope as env

    samples = env.nose_samples(tool, fits.spacing)
    twin = _EnvelopeTwin(fits, tool, samples, *env.sample_range(samples, fits.steepest, tool),
                         env.GAP_SPACINGS * fits.spacing, max(env.CONTACT_TOL_MM,
                                                              fits.threshold),
                         env.GOLDEN_STEPS, FIRST_GOLDEN_STEPS,
                         CROSSING_STEPS)
    rows = [twin(np.asarray(p, float)) for p in query_xy]
    return (np.array([row[0] for row in rows]), np.array([row[1] for row in rows]),
            np.array([row[2] for row in rows]), np.array([row[3] for row in rows]),
            np.array([row[4] for row in rows]))

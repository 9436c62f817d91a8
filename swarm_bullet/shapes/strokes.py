"""Stroke sampling for text at small n: points along a glyph's medial axis.

The medial axis (skeleton) of each glyph piece is approximated from the Voronoi diagram of its densified
outline. Points along it are placed by a centroidal Voronoi tessellation (Lloyd iterations from
farthest-point seeds), or, when that leaves gaps, by a greedy walk at one common spacing.
Everything is deterministic.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, minimum_spanning_tree
from scipy.spatial import cKDTree
from shapely.geometry import Polygon


class Skeleton:
    """Approximate medial axis of a polygon (Voronoi of its densified boundary), as dense samples."""

    def __init__(self, poly: Polygon, h: float = 0.004, frac: float = 0.75):
        from scipy.spatial import Voronoi

        self.poly = poly
        gb = poly.segmentize(h)
        rings = [gb.exterior, *gb.interiors]
        pts = np.vstack([np.asarray(r.coords)[:-1] for r in rings])
        rep = poly.representative_point()
        self.fallback = np.array([[rep.x, rep.y]])
        self.radius = float(shapely.distance(poly.boundary, rep))
        self.samples = self.fallback
        self.length = 0.0
        if len(pts) < 4:
            return
        vor = Voronoi(pts)
        v = vor.vertices
        inside = shapely.contains_xy(poly, v[:, 0], v[:, 1])
        r = np.zeros(len(v))
        r[inside] = shapely.distance(poly.boundary, shapely.points(v[inside]))
        if not inside.any():
            return
        rmax = float(np.percentile(r[inside], 90))
        self.radius = rmax
        keep = inside & (r >= frac * rmax)
        ridges = np.array([rv for rv in vor.ridge_vertices if rv[0] >= 0 and rv[1] >= 0], dtype=int).reshape(-1, 2)
        ridges = ridges[keep[ridges[:, 0]] & keep[ridges[:, 1]]]
        if len(ridges) == 0:
            return
        # keep the largest connected part of the kept ridges
        m = len(v)
        graph = coo_matrix((np.ones(len(ridges)), (ridges[:, 0], ridges[:, 1])), shape=(m, m))
        _, lab = connected_components(graph, directed=False)
        seg_len = np.linalg.norm(v[ridges[:, 1]] - v[ridges[:, 0]], axis=1)
        comp_len = np.bincount(lab[ridges[:, 0]], weights=seg_len, minlength=lab.max() + 1)
        main = int(np.argmax(comp_len))
        sel = lab[ridges[:, 0]] == main
        ridges, seg_len = ridges[sel], seg_len[sel]
        step = h / 2
        samples = []
        for (a, b), length in zip(ridges, seg_len):
            k = max(1, int(math.ceil(length / step)))
            t = (np.arange(k) + 0.5) / k
            samples.append(v[a] + t[:, None] * (v[b] - v[a]))
        samples = np.vstack(samples)
        samples = samples[shapely.contains_xy(poly, samples[:, 0], samples[:, 1])]
        if len(samples):
            # canonical order so that results do not depend on Voronoi's internal numbering
            samples = np.round(samples, 9)
            samples = np.unique(samples, axis=0)
            self.samples = samples
            self.length = float(seg_len.sum())


def _lloyd(samples: np.ndarray, centres: np.ndarray, iters: int = 150) -> np.ndarray:
    tree = cKDTree(samples)
    k = len(centres)
    for _ in range(iters):
        _, lab = cKDTree(centres).query(samples)
        cnt = np.bincount(lab, minlength=k)
        sx = np.bincount(lab, weights=samples[:, 0], minlength=k)
        sy = np.bincount(lab, weights=samples[:, 1], minlength=k)
        new = centres.copy()
        ok = cnt > 0
        new[ok] = np.c_[sx[ok] / cnt[ok], sy[ok] / cnt[ok]]
        _, ii = tree.query(new)
        new = samples[ii]
        if np.array_equal(new, centres):
            break
        centres = new
    return centres


def _farthest_points(samples: np.ndarray, k: int, start: int) -> np.ndarray:
    """k of the samples, from `start` on, each the farthest from those already chosen."""
    idx = [start]
    d = np.linalg.norm(samples - samples[start], axis=1)
    for _ in range(k - 1):
        j = int(np.argmax(d))
        idx.append(j)
        d = np.minimum(d, np.linalg.norm(samples - samples[j], axis=1))
    return samples[idx].copy()


def spread(points: np.ndarray) -> tuple[float, float]:
    """(min pair distance, longest edge of the minimum spanning tree)."""
    if len(points) < 2:
        return math.inf, 0.0
    diff = points[:, None, :] - points[None, :, :]
    dist = np.sqrt((diff ** 2).sum(-1))
    iu = np.triu_indices(len(points), 1)
    dmin = float(dist[iu].min())
    if dmin <= 0:
        return 0.0, math.inf
    mst = minimum_spanning_tree(dist).toarray()
    return dmin, float(mst.max())


def stroke_points(sk: Skeleton, k: int):
    """k points along the skeleton: the most even of several deterministic CVT runs."""
    s = sk.samples
    if k == 1 or len(s) <= k:
        if len(s) < k:
            return None
        if k == 1:
            c = sk.poly.centroid
            p = np.array([[c.x, c.y]]) if sk.poly.contains(c) else sk.fallback
            return p, math.inf, 1.0
    starts = 8 if k <= 40 else 3
    order = np.argsort(s[:, 0] + 0.37 * s[:, 1], kind="stable")
    best = None
    for q in range(starts):
        i0 = int(order[int(round(q * (len(s) - 1) / max(starts - 1, 1)))])
        c = _lloyd(s, _farthest_points(s, k, i0))
        dmin, mst = spread(c)
        if dmin <= 0:
            continue
        ratio = mst / dmin
        key = (round(ratio, 6), q)
        if best is None or key < best[0]:
            best = (key, c, dmin, ratio)
    if best is None:
        return None
    _, c, dmin, ratio = best
    # local search: move the most crowded point to the least covered skeleton sample, re-relax, keep the best
    for _ in range(40 if k <= 60 else 10):
        if ratio <= 1.3:
            break
        d = np.sqrt(((c[:, None, :] - c[None, :, :]) ** 2).sum(-1))
        np.fill_diagonal(d, np.inf)
        i, j = np.unravel_index(int(np.argmin(d)), d.shape)
        second = np.sort(d, axis=1)[:, 1]
        drop = i if (second[i], i) < (second[j], j) else j
        rest = np.delete(c, drop, axis=0)
        gap, _ = cKDTree(rest).query(s)
        trial = _lloyd(s, np.vstack([rest, s[int(np.argmax(gap))]]), iters=30)
        tmin, tmst = spread(trial)
        if tmin <= 0:
            break
        if tmst / tmin < ratio - 1e-9:
            c, dmin, ratio = trial, tmin, tmst / tmin
        else:
            break
    return c, dmin, ratio


class _Walk:
    """Greedy placement along a skeleton in order of geodesic distance from a fixed start: every new point is
    the first sample at least d from all placed points, hence within d + sample gap of one of them."""

    def __init__(self, sk: Skeleton):
        from scipy.sparse.csgraph import dijkstra

        self.samples = s = sk.samples
        self.tree = cKDTree(s)
        if len(s) == 1:
            self.order = np.array([0])
            return
        pairs = self.tree.query_pairs(0.006, output_type="ndarray")
        w = np.linalg.norm(s[pairs[:, 0]] - s[pairs[:, 1]], axis=1)
        m = len(s)
        graph = coo_matrix((w, (pairs[:, 0], pairs[:, 1])), shape=(m, m)).tocsr()
        start = int(np.argmin(s[:, 0] + s[:, 1]))
        dist = dijkstra(graph, directed=False, indices=start)
        reach = np.isfinite(dist)
        self.order = np.nonzero(reach)[0][np.lexsort((np.nonzero(reach)[0], dist[reach]))]

    def place(self, d: float) -> np.ndarray:
        blocked = np.zeros(len(self.samples), dtype=bool)
        chosen = []
        for i in self.order:
            if blocked[i]:
                continue
            chosen.append(i)
            blocked[self.tree.query_ball_point(self.samples[i], d * (1 - 1e-12))] = True
        return self.samples[chosen]


def walk_strokes(skels_flat, n: int):
    """Points along all pieces at one common spacing d (font units), found by bisection; returns (sets, d)."""
    walks = [_Walk(sk) for sk in skels_flat]

    def count(d):
        sets = [w.place(d) for w in walks]
        return sum(len(x) for x in sets), sets

    lo, hi = 1e-4, 2.0
    c_hi, sets_hi = count(hi)
    if c_hi > n:
        return None
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        c, sets = count(mid)
        if c >= n:
            lo = mid
            if c == n:
                break
        else:
            hi = mid
    c, sets = count(lo)
    # drop the last placed points (nothing placed earlier depends on them) from the fullest pieces
    sets = [list(x) for x in sets]
    for _ in range(c - n):
        j = max(range(len(sets)), key=lambda q: (len(sets[q]), -q))
        if len(sets[j]) <= 1:
            return None
        sets[j].pop()
    return [np.asarray(x) for x in sets], lo



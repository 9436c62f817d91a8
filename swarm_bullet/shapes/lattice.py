"""Lattice fit of a region: the square lattice of the spacing, scaled and trimmed to exactly n points.

The region is scaled (bisection on the scale) until its largest 8-connected set of lattice points has at
least ``n`` points, for each of four lattice phases; the phase with the fewest surplus points wins and
the surplus is removed at the boundary, least deep point first, never a point whose removal would
disconnect the set (the paper's Fig. 5/6 sample shapes on this lattice).
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from scipy import ndimage
from shapely import affinity
from shapely.geometry import MultiPolygon, Polygon

from ..budgets import check_budget, limit
from ..errors import InputError
from .shape import join_parts, outline_rings

_MAX_DROP = 0.25              # a user region may lose at most this share of its lattice points to specks
_LATTICE_PHASES = ((0.0, 0.0), (0.5, 0.0), (0.0, 0.5), (0.5, 0.5))
_EIGHT = np.ones((3, 3), dtype=bool)  # 8-connectivity


_PARTS_TESTED_WHOLE = 16      # a region of more separate parts is tested part by part


def _indexed_parts(piece):
    """(parts, their bounds) of a region of many separate parts, prepared; None for a region of few parts.

    A point is inside a valid multi-part region exactly when it is inside one of its parts, so testing
    each part on the lattice points of its own bounding box gives the same mask as testing the whole,
    with work that grows with the parts' area instead of the region's bounding box.
    """
    parts = list(getattr(piece, "geoms", ()))
    if len(parts) <= _PARTS_TESTED_WHOLE:
        return None
    parts = np.array(parts, dtype=object)
    shapely.prepare(parts)
    return parts, shapely.bounds(parts)


class Lattice:
    """Lattice points of spacing l inside one or more pieces scaled by s (shared lattice, shared origin)."""

    def __init__(self, pieces, spacing: float, phase, what: str = "shape"):
        self.pieces = list(pieces)
        for p in self.pieces:
            shapely.prepare(p)
        self.bounds = [p.bounds for p in pieces]
        self.parts = [_indexed_parts(p) for p in self.pieces]
        self.l = spacing
        self.phase = phase
        self.what = what

    def _ranges(self, k: int, s: float):
        l, (px, py) = self.l, self.phase
        x0, y0, x1, y1 = self.bounds[k]
        i0, i1 = math.floor(x0 * s / l - px) - 1, math.ceil(x1 * s / l - px) + 1
        j0, j1 = math.floor(y0 * s / l - py) - 1, math.ceil(y1 * s / l - py) + 1
        return i0, i1, j0, j1

    def cells(self, s: float) -> int:
        """Lattice points tested at scale s: those in the bounding boxes of the pieces."""
        total = 0
        for k in range(len(self.pieces)):
            i0, i1, j0, j1 = self._ranges(k, s)
            total += (i1 - i0 + 1) * (j1 - j0 + 1)
        return total

    def check_cells(self, s: float, n: int) -> None:
        """Refuse a scale whose lattice is above the max_lattice_points budget, before allocating it."""
        cells = self.cells(s)
        if cells > limit("max_lattice_points"):
            try:
                check_budget("max_lattice_points", cells, f"{self.what} at n = {n}")
            except InputError as exc:
                raise InputError(f"{exc}. A region that needs this many is thin or in many separate parts "
                                 "compared with its bounding box: join its parts or choose another n") from None

    def grid(self, k: int, s: float):
        """Index ranges, coordinates (geometry frame) and inside mask of piece k at scale s."""
        l, (px, py) = self.l, self.phase
        i0, i1, j0, j1 = self._ranges(k, s)
        xs = l * (np.arange(i0, i1 + 1) + px) / s
        ys = l * (np.arange(j0, j1 + 1) + py) / s
        if self.parts[k] is None:
            X, Y = np.meshgrid(xs, ys)
            return i0, j0, shapely.contains_xy(self.pieces[k], X, Y)
        return i0, j0, self._inside_by_parts(k, xs, ys)

    def _inside_by_parts(self, k: int, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Inside mask of a many-part piece: each part tested on the lattice points of its bounding box only."""
        parts, bounds = self.parts[k]
        c0, c1 = np.searchsorted(xs, bounds[:, 0], "left"), np.searchsorted(xs, bounds[:, 2], "right")
        r0, r1 = np.searchsorted(ys, bounds[:, 1], "left"), np.searchsorted(ys, bounds[:, 3], "right")
        w, h = np.maximum(c1 - c0, 0), np.maximum(r1 - r0, 0)
        counts = w * h
        total = int(counts.sum())
        if total > limit("max_lattice_points"):
            check_budget("max_lattice_points", total, f"{self.what} (part by part)")
        part = np.repeat(np.arange(len(parts)), counts)
        local = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
        cols = c0[part] + local % w[part]
        rows = r0[part] + local // w[part]
        hit = shapely.contains_xy(parts[part], xs[cols], ys[rows])
        inside = np.zeros((len(ys), len(xs)), dtype=bool)
        inside[rows[hit], cols[hit]] = True
        return inside

    def largest(self, k: int, s: float):
        i0, j0, inside = self.grid(k, s)
        total = int(inside.sum())
        if total == 0:
            return i0, j0, inside, 0, 0
        lab, count = ndimage.label(inside, structure=_EIGHT)
        if count > 1:
            sizes = np.bincount(lab.ravel())[1:]
            keep = int(np.argmax(sizes)) + 1
            inside = lab == keep
        return i0, j0, inside, int(inside.sum()), total

    def count(self, s: float):
        kept = total = 0
        for k in range(len(self.pieces)):
            _, _, _, a, b = self.largest(k, s)
            kept += a
            total += b
        return kept, total


def _fit_scale(lat: Lattice, n: int, s0: float, apart: float | None = None):
    """Smallest scale found by bisection whose kept lattice count is >= n (count is nearly monotone).

    With `apart` (a share), the search stops growing the scale once the region has at least
    4 n / (1 - apart) lattice points but its largest connected part has fewer than n: at any larger
    scale it would lose more than that share to separate parts, so it is refused anyway; the scale
    and counts reached are returned.
    """
    cache = {}

    def points_at(s):
        """The lattice points the largest connected part holds at scale s (cached)."""
        if s not in cache:
            lat.check_cells(s, n)
            cache[s] = lat.count(s)
        return cache[s][0]

    lo, hi = s0 * 0.7, s0 * 1.4
    for _ in range(80):
        if points_at(hi) >= n:
            break
        if apart is not None and cache[hi][1] >= 4 * n / (1 - apart):
            return hi, cache[hi]
        lo, hi = hi, hi * 1.6
    else:
        raise InputError(f"could not fit {n} targets into {lat.what} (is it empty?)")
    for _ in range(80):
        if points_at(lo) < n or lo < 1e-12:
            break
        hi, lo = lo, lo * 0.6
    for _ in range(60):
        if points_at(hi) == n or (hi - lo) <= 1e-10 * hi:
            break
        mid = 0.5 * (lo + hi)
        if points_at(mid) >= n:
            hi = mid
        else:
            lo = mid
    return hi, cache[hi]


def _is_simple(m: np.ndarray, r: int, c: int) -> bool:
    """True when removing foreground cell (r, c) of padded mask m keeps its 8-neighbours connected locally."""
    win = m[r - 1:r + 2, c - 1:c + 2].copy()
    win[1, 1] = False
    if not win.any():
        return False
    _, count = ndimage.label(win, structure=_EIGHT)
    return count == 1


def _still_connected(m: np.ndarray, r: int, c: int) -> bool:
    """Global check (slower than _is_simple): is mask m still one 8-component without cell (r, c)?"""
    m2 = m.copy()
    m2[r, c] = False
    _, count = ndimage.label(m2, structure=_EIGHT)
    return count == 1


def _neighbours(m: np.ndarray) -> np.ndarray:
    return ndimage.convolve(m.astype(np.int16), np.ones((3, 3), dtype=np.int16), mode="constant") - m


def _trim(masks, depths, k_remove: int):
    """Remove k cells in total from the padded masks: least deep boundary cells whose removal keeps each
    mask connected and non-empty. Returns the masks (modified in place)."""
    for _ in range(k_remove):
        best = None
        for idx, m in enumerate(masks):
            if m.sum() <= 1:
                continue
            nb = _neighbours(m)
            rr, cc = np.nonzero(m & (nb < 8))
            if len(rr) == 0:
                continue
            d = depths[idx][rr, cc]
            order = np.lexsort((cc, rr, nb[rr, cc], np.round(d, 9)))
            for o in order:
                r, c = int(rr[o]), int(cc[o])
                if _is_simple(m, r, c) or _still_connected(m, r, c):
                    key = (round(float(d[o]), 9), int(nb[r, c]), idx, r, c)
                    if best is None or key < best[0]:
                        best = (key, idx, r, c)
                    break
        if best is None:
            raise InputError("internal: could not remove a boundary target without disconnecting the shape")
        _, idx, r, c = best
        masks[idx][r, c] = False
    return masks


def lattice_solution(lat: Lattice, n: int, s: float):
    """Masks (padded by 1), grid origins and depths of all pieces at scale s, trimmed to n points."""
    masks, origins, depths = [], [], []
    for k, piece in enumerate(lat.pieces):
        i0, j0, keep, _, _ = lat.largest(k, s)
        m = np.pad(keep, 1)
        i0, j0 = i0 - 1, j0 - 1
        jj, ii = np.nonzero(m)
        depth = np.zeros(m.shape)
        if len(ii):
            x = lat.l * (ii + i0 + lat.phase[0]) / s
            y = lat.l * (jj + j0 + lat.phase[1]) / s
            depth[jj, ii] = shapely.distance(piece.boundary, shapely.points(x, y)) * s
        masks.append(m)
        origins.append((i0, j0))
        depths.append(depth)
    total = sum(int(m.sum()) for m in masks)
    if total > n:
        _trim(masks, depths, total - n)
    return masks, origins


def scale_guess(area: float, n: int, spacing: float) -> float:
    return spacing * math.sqrt(max(n, 1) / max(area, 1e-12))


def best_phase(pieces, n: int, spacing: float, what: str = "shape", apart: float | None = None):
    """(lattice, scale, kept, total) of the lattice phase that fits n targets with the fewest surplus points."""
    area = sum(p.area for p in pieces)
    s0 = scale_guess(area, n, spacing)
    best = None
    for idx, phase in enumerate(_LATTICE_PHASES):
        lat = Lattice(pieces, spacing, phase, what)
        s, (kept, total) = _fit_scale(lat, n, s0, apart)
        dropped = total - kept
        key = (2 * dropped + (kept - n), idx)
        if best is None or key < best[0]:
            best = (key, lat, s, kept, total)
    return best[1:]


def region_targets(geom, n: int, spacing: float, allow_drop: bool, what: str):
    """(targets (n, 2), outline rings) of a region: n points of the square lattice of `spacing`
    inside it, scaled to fit; `allow_drop` (built-ins) lets it lose more than _MAX_DROP of its
    points to separate parts; `what` names the source in messages."""
    geom = _clean_region(geom, what)
    # work in a frame centred on the bounding box
    x0, y0, x1, y1 = geom.bounds
    c = ((x0 + x1) / 2, (y0 + y1) / 2)
    geom = affinity.translate(geom, -c[0], -c[1])
    lat, s, kept, total = best_phase([geom], n, spacing, what, None if allow_drop else _MAX_DROP)
    if not allow_drop and total > 0 and (total - kept) > _MAX_DROP * total:
        raise InputError(_falls_apart_message(geom, n, spacing, what, total - kept, total))
    masks, origins = lattice_solution(lat, n, s)
    pts = mask_points(masks[0], origins[0], lat)
    outline = outline_rings(affinity.scale(geom, s, s, origin=(0, 0)))
    return pts, outline


def mask_points(m, origin, lat: Lattice, shift=(0, 0)):
    jj, ii = np.nonzero(m)
    i = ii + origin[0] + shift[0]
    j = jj + origin[1] + shift[1]
    order = np.lexsort((i, -j))   # rows top to bottom, then left to right
    return np.c_[lat.l * (i[order] + lat.phase[0]), lat.l * (j[order] + lat.phase[1])]


def _falls_apart_message(geom, n, spacing, what, dropped, total) -> str:
    # scan sizes for counts that keep (almost) the whole region connected
    area = geom.area
    s_n = scale_guess(area, n, spacing)
    lat = Lattice([geom], spacing, _LATTICE_PHASES[0], what)
    ok = []
    for e in np.linspace(-4, 4, 81):
        s = s_n * 2.0 ** e
        if lat.cells(s) > limit("max_lattice_points"):
            continue
        kept, tot = lat.count(s)
        if tot and tot - kept <= 0.02 * tot:
            ok.append(kept)
    hint = ""
    below = [k for k in ok if k < n]
    above = [k for k in ok if k > n]
    if below or above:
        parts = []
        if below:
            parts.append(f"n <= {max(below)}")
        if above:
            parts.append(f"n >= {min(above)}")
        hint = f"; its targets stay connected for {' or '.join(parts)}"
    return (f"{what} falls apart at n = {n}: {dropped} of {total} lattice points are not connected "
            f"to the largest part at 1.5 x spacing{hint} (join its parts or choose another n)")


def _clean_region(geom, what: str):
    if geom is None or geom.is_empty:
        raise InputError(f"{what} is empty")
    if not geom.is_valid:
        geom = shapely.make_valid(geom)
    polys = [g for g in getattr(geom, "geoms", [geom]) if isinstance(g, (Polygon, MultiPolygon))]
    geom = join_parts(polys) if polys else Polygon()
    if geom.is_empty or geom.area <= 0:
        raise InputError(f"{what} has no area (expected a closed region)")
    return geom



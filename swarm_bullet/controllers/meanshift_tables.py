"""Sorted pair tables for the mean-shift law: (group, distance) ordering, runs and first entries.

The law works on flat lists of (robot, target) or (robot, neighbour) pairs. Sorting such a list by
(group, distance) once lets "the nearest entry with property X" be read as the first marked entry of
each group, with no sort per query.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from .safety import as_complex, filled


def group_order(group: np.ndarray, dist: np.ndarray, r_s: float, groups: int, keys: bool = True,
                index: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    """The order that sorts entries by (group, dist), for integer groups in [0, groups) and distances in [0, r_s],
    and the sorted keys (int64; equal keys are ties; None unless `keys`). `index`: np.arange(len(group)), if known.

    key = group (2 r_s + 1) + dist is a float >= 0, and non-negative doubles order like their IEEE bit
    patterns read as int64. The entry index is written into the low bits of that pattern, so one
    np.sort of int64 gives the order (about 2x faster than np.argsort of the float key). Distances
    that differ by less than those low bits are a tie (about 1e-9 m at n = 350, 3e-8 m at n = 2000),
    and ties keep their input order. If that tie width would exceed 1e-7 m (several thousand robots),
    a stable np.argsort of the float key is used instead (exact ties only).
    """
    key = group * (2.0 * r_s + 1.0) + dist
    count = len(key)
    bits = max(count - 1, 1).bit_length()
    if groups * (2.0 * r_s + 1.0) * 2.0 ** (bits - 52) > 1e-7:             # the largest key's tie width: too coarse
        order = np.argsort(key, kind="stable")
        return order, key[order].view(np.int64) if keys else None
    low = (1 << bits) - 1
    packed = key.view(np.int64)
    packed &= ~low
    packed |= np.arange(count) if index is None else index
    packed.sort()
    return packed & low, packed & ~low if keys else None


def tie_width(groups: int, r_s: float, count: int) -> float:
    """A bound (m) on how far out of distance order `group_order` can put two entries of one group: the
    low bits of the key it overwrites, and the rounding of the key itself (4x the largest key's tie width)."""
    bits = max(count - 1, 1).bit_length()
    top = groups * (2.0 * r_s + 1.0)
    return top * 2.0 ** ((0 if top * 2.0 ** (bits - 52) > 1e-7 else bits) - 50)


def run_starts(values: np.ndarray, firsts: np.ndarray | None = None, index: np.ndarray | None = None) -> np.ndarray:
    """For a sorted array, the index of the first element equal to each element (`firsts`: run_firsts(values),
    `index`: np.arange(len(values)), if known)."""
    firsts = run_firsts(values) if firsts is None else firsts
    if len(values) > 4096:                                                  # each run's first index, repeated
        start = firsts.nonzero()[0]                                         # over its run (about 2x faster
        length = np.empty_like(start)                                       # than the running maximum there)
        length[:-1] = start[1:] - start[:-1]
        length[-1:] = len(values) - start[-1:]
        return start.repeat(length)
    start = np.arange(len(values)) * firsts if index is None else index * firsts   # a run's first element keeps
    return np.maximum.accumulate(start, out=start)                          # its index, the rest of the run carry it


def run_firsts(groups: np.ndarray) -> np.ndarray:
    """For a sorted array, True at the first element of each run of equal elements."""
    starts = np.empty(len(groups), bool)
    starts[:1] = True
    np.not_equal(groups[1:], groups[:-1], out=starts[1:])
    return starts


def first_where(robot: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Index of each robot's first entry with `mask` set, for entries already sorted by robot (and,
    within a robot, by preference: the robot-target table is sorted by distance, so this is the nearest)."""
    idx = mask.nonzero()[0]
    return idx[run_firsts(robot[idx])]


class NeighbourPairs(NamedTuple):
    """Directed neighbour pairs (i, j), i != j, within r_s (safety.neighbour_pairs): N_i without i."""

    i: np.ndarray
    j: np.ndarray
    dist: np.ndarray        # ||p_i - p_j||
    offset: np.ndarray      # p_i - p_j as complex x + iy


def heard_value(values: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """What robot j broadcast last cycle (`values[j]`) as robot i hears it, for pairs (i, j) that
    `meanshift.heard_pairs` returned (a sensed neighbour beyond the radio's range is never read here)."""
    return values[j]


class SensedTargets(NamedTuple):
    """Every (robot, target) pair within r_s, in no order (meanshift.sense: every robot's Q_i),
    and the target tree it came from."""

    robot: np.ndarray
    target: np.ndarray
    dist: np.ndarray        # ||q_k - p_i||, as the target tree's own queries give it
    r_s: float
    tree: Any               # cKDTree over Q
    holder: np.ndarray | None = None  # int8: is i the nearest robot to q_k (meanshift_density.holder_marks)


def nearest_target(sensed: SensedTargets, P: np.ndarray, robots: np.ndarray, n: int, within: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For the robots whose index is in `robots` (repeats allowed), the nearest target if that is within
    `within` m, as three arrays over all n robots: distance, target index and index of the pair in `sensed`;
    (inf, -1, -1) for a robot with none and for the robots not asked about. Read from the sensed pairs when
    `within` <= r_s (`nearest_pair`), else from the tree (pair index -1)."""
    dist = filled(n, np.inf)
    target = filled(n, -1, np.int64)
    if within <= sensed.r_s:
        pair = nearest_pair(sensed, robots, n, within)
        found = (pair >= 0).nonzero()[0]
        dist[found], target[found] = sensed.dist[pair[found]], sensed.target[pair[found]]
        return dist, target, pair
    d, k = sensed.tree.query(P[robots])
    near = (d <= within).nonzero()[0]
    dist[robots[near]], target[robots[near]] = d[near], k[near]
    return dist, target, filled(n, -1, np.int64)


def nearest_pair(sensed: SensedTargets, robots: np.ndarray, n: int, within: float) -> np.ndarray:
    """For the robots whose index is in `robots` (repeats allowed), the index in `sensed` of the pair with
    its nearest target, if that is within `within` (<= r_s) m, as an array over all n robots (-1: none, or
    not asked). The sensed pairs hold every target within r_s, with the distances the tree's
    nearest-neighbour query returns; exact ties go to the lower target index."""
    asked = np.zeros(n, bool)
    asked[robots] = True
    sel = (asked[sensed.robot] & (sensed.dist <= within)).nonzero()[0]
    c = sensed.robot[sel]
    order = np.lexsort((sensed.target[sel], sensed.dist[sel], c))
    first = order[run_firsts(c[order])]
    pair = filled(n, -1, np.int64)
    pair[c[first]] = sel[first]
    return pair


def neighbours_to_targets(nb: NeighbourPairs, P: np.ndarray, Q: np.ndarray, robots: np.ndarray,
                          targets: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """For chosen `robots` (each with one target, `targets`): every neighbour pair (i, j) whose i is one of
    them, as (sel, c, j, d_j): the pairs' indices into `nb`, the position of i in `robots`, the neighbour j,
    and ||q_k - p_j|| for i's target k."""
    slot = filled(n, -1, np.int64)
    slot[robots] = np.arange(len(robots))
    sel = (slot[nb.i] >= 0).nonzero()[0]
    c, j = slot[nb.i[sel]], nb.j[sel]
    to = as_complex(Q)[targets[c]] - as_complex(P)[j]
    return sel, c, j, np.hypot(to.real, to.imag)


class Moves:
    """The robots that go straight onto a target this cycle (capture, shift, follow, commit) and each one's
    offset q_k - p_i (x + iy). A later stage's move replaces an earlier one; `apply` then sets those
    robots' v^p to gain (q_k - p_i) at once (meanshift_capture.capture_gains)."""

    def __init__(self, n: int) -> None:
        self.moved = np.zeros(n, bool)
        self.offset = np.empty(n, complex)

    def set(self, robots: np.ndarray, offsets: np.ndarray) -> None:
        self.moved[robots] = True
        self.offset[robots] = offsets

    def apply(self, mean_shift: np.ndarray, gain: Any) -> None:
        """Overwrite the moved robots' rows of `mean_shift` (a C-contiguous (n, 2) float array) with
        gain (q_k - p_i) (`gain`: a number or one per robot)."""
        robots = self.moved.nonzero()[0]
        if len(robots):
            scale = gain[robots][:, None] if isinstance(gain, np.ndarray) else gain
            rows = scale * self.offset[robots].view(float).reshape(-1, 2)
            as_complex(mean_shift)[robots] = rows.view(complex).ravel()          # (a 1-d write: cheaper)

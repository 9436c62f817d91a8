"""Shift claims for the mean-shift law's improved variant (`MeanShiftParams.shift_claims`, off by default).

The shift (meanshift_capture.capture_and_shift) lets a settled robot step onto a free target within
`shift_angle` of its hop gradient (8). Nothing stops two robots from starting toward one free target in
the same cycle: in a lattice every free target has up to four settled neighbours one spacing away, and a
robot arriving from outside may be capturing it at the same time. The next cycle `shift_commit` keeps
only the robot nearest the target; the others go back onto the targets they left. In the bulk fill of
star, forbidden and dna (kinematic, n = 200-350, seed 0) 60 % of all the times a robot left a target
ended back on the same target 0.2 s later, after a 0.2 m excursion, and a robot that lost often started
again toward the same target in the next cycles (docs/controller.md, "Where the bulk fill loses time").

A claim is a robot's stated intent to move onto a target. Robot i does not start a shift onto target k
when it can tell that a nearer robot already goes there:

- "sensed": a robot it senses within the capture radius of q_k and nearer q_k than i (that robot
  captures k this cycle if it is the nearest robot to it, capture_unique);
- "heard": a neighbour it hears broadcast last cycle that it was moving onto k (its capture or shift
  target, `MeanShiftState.moving_onto`) and is nearer q_k than i (ties to the lower index);
- "both": either;
- "rank": neither claim, but an order that every candidate can evaluate in the same cycle: a neighbour
  it hears that was settled last cycle ("capturing"), stands within 1.5 spacings of q_k and broadcast a
  lower hop count (7) than i's own (nearer the blocked robots: its move carries the vacancy further
  toward them), or the same with a smaller distance to q_k, goes first.

It then takes its next free target within the angle, or keeps its own. Only what the paper's robots
have is used: positions sensed within r_s and the previous cycle's broadcasts over the heard pairs.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .meanshift_density import LivePairs
from .meanshift_tables import NeighbourPairs, heard_value, neighbours_to_targets
from .safety import as_complex

CLAIM_MODES = ("off", "sensed", "heard", "both", "rank")


def claimed_by_nearer(cand: np.ndarray, live: LivePairs, P: np.ndarray, Q: np.ndarray, nb: NeighbourPairs,
                      heard: NeighbourPairs, moving_onto: np.ndarray | None, radius: float, n: int, mode: str,
                      rank: tuple | None = None) -> np.ndarray:
    """`cand` (per live pair: i could shift onto k) without the pairs a nearer robot claims (module doc).
    `moving_onto`: last cycle's broadcast capture or shift target per robot (-1: none); `radius`: the
    capture radius; `rank` ("rank"): (hop counts heard, each robot's own h_i, last cycle's "capturing",
    spacing)."""
    idx = cand.nonzero()[0]
    if not len(idx):
        return cand
    robots, targets, d_i = live.robot[idx], live.target[idx], live.dist[idx]
    claimed = np.zeros(len(idx), bool)
    if mode in ("sensed", "both"):
        _, c, _, d_j = neighbours_to_targets(nb, P, Q, robots, targets, n)
        near = (d_j <= radius) & (d_j < d_i[c] - 1e-9)
        claimed[c[near]] = True
    if mode in ("heard", "both") and moving_onto is not None:
        claimed |= heard_claims(robots, targets, d_i, P, Q, heard, moving_onto, len(Q))
    if mode == "rank" and rank is not None:
        claimed |= outranked(robots, targets, d_i, P, Q, heard, *rank)
    if not np.count_nonzero(claimed):
        return cand
    out = cand.copy()
    out[idx[claimed]] = False
    return out


def heard_claims(robots: np.ndarray, targets: np.ndarray, d_i: np.ndarray, P: np.ndarray, Q: np.ndarray,
                 heard: NeighbourPairs, moving_onto: np.ndarray, m: int) -> np.ndarray:
    """Per candidate (robot i, target k, ||q_k - p_i||): did a neighbour i hears broadcast last cycle that it
    was moving onto k, from nearer q_k than i (as near: the lower index)?"""
    mine = np.zeros(len(P), bool)
    mine[robots] = True
    sel = mine[heard.i].nonzero()[0]
    i, j = heard.i[sel], heard.j[sel]
    k = heard_value(moving_onto, i, j)
    has = (k >= 0).nonzero()[0]
    i, j, k = i[has], j[has], k[has]
    if not len(i):
        return np.zeros(len(robots), bool)
    qz, pz = as_complex(Q), as_complex(P)
    d_j, d_own = np.abs(qz[k] - pz[j]), np.abs(qz[k] - pz[i])
    ahead = (d_j < d_own - 1e-9) | ((np.abs(d_j - d_own) <= 1e-9) & (j < i))
    keys = np.unique(i[ahead] * m + k[ahead])
    return np.isin(robots * m + targets, keys)


def outranked(robots: np.ndarray, targets: np.ndarray, d_i: np.ndarray, P: np.ndarray, Q: np.ndarray,
              heard: NeighbourPairs, h_heard: np.ndarray, h_own: np.ndarray, settled: np.ndarray, spacing: float
              ) -> np.ndarray:
    """Per candidate (robot i, target k, ||q_k - p_i||): does a heard neighbour j that was settled last cycle,
    within 1.5 spacings of q_k, go first (a lower broadcast h_j than i's h_i; equal: nearer q_k, then the
    lower index)?"""
    order = np.argsort(heard.i, kind="stable")                          # every heard pair of each candidate's i
    lo, hi = np.searchsorted(heard.i[order], robots), np.searchsorted(heard.i[order], robots, side="right")
    count = hi - lo
    c = np.repeat(np.arange(len(robots)), count)
    sel = order[np.repeat(lo - np.cumsum(count) + count, count) + np.arange(count.sum())]
    j = heard.j[sel]
    ok = heard_value(settled, heard.i[sel], j).nonzero()[0]
    c, j = c[ok], j[ok]
    d_j = np.abs(as_complex(Q)[targets[c]] - as_complex(P)[j])
    h_j, h_i = heard_value(h_heard, robots[c], j), h_own[robots[c]]
    first = (d_j <= 1.5 * spacing + 1e-9) & ((h_j < h_i) | ((h_j == h_i) & ((d_j < d_i[c] - 1e-9) | (
        (np.abs(d_j - d_i[c]) <= 1e-9) & (j < robots[c])))))
    return np.bincount(c[first], minlength=len(robots)) > 0


def shift_claims_filter(live: LivePairs, P: np.ndarray, Q: np.ndarray, nb: NeighbourPairs, heard: NeighbourPairs,
                        moving_onto: np.ndarray | None, radius: float, n: int, mode: str, rank: tuple | None = None
                        ) -> Callable[[np.ndarray], np.ndarray] | None:
    """The filter capture_and_shift applies to its shift candidates (None: `shift_claims` is off)."""
    if mode == "off":
        return None
    return lambda cand: claimed_by_nearer(cand, live, P, Q, nb, heard, moving_onto, radius, n, mode, rank)

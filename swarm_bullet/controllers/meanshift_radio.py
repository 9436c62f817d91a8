"""The mean-shift law with a radio shorter than the sensing range (`Sensed.comm_range` < r_s).

A robot then senses some neighbours it does not hear: it knows where they are, not what they
broadcast (hop counts, vacancy reports, "capturing", "shifting"). The paper's law assumes the two
ranges are one (Sec. III: r_s is the sensing and the communication range). These rules make the
improved variant work when they are not; each is its own `MeanShiftParams` field, and with a radio
that reaches as far as sensing none of them ever acts (every sensed neighbour is heard).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .meanshift_tables import NeighbourPairs, neighbours_to_targets


def approach_unheard(P: np.ndarray, Q: np.ndarray, waiting: np.ndarray, nb: NeighbourPairs,
                     comm_range: float | None, target_tree: Any, speed: float) -> np.ndarray:
    """`earshot_speed`: a `waiting` robot (every weight (15) zero, no vacancy report to follow) moves
    toward its nearest target at `speed` while the robot holding that target - the sensed neighbour
    nearest it, nearer than i - is out of its radio range.

    Such a robot sees the shape taken and waits for a report or a shift to reach it; both travel only
    over heard pairs. A robot stranded 1.5-1.7 m outside the shape, with a 1.5 m radio inside a 1.7 m
    sensing range, hears none of the settled robots, so neither ever does, and it waits for good
    (with every other robot settled). Moving until it hears the holder of its nearest target puts it
    in the relay, and makes it a blocked neighbour (h = 0) that the holder can shift away from.
    Returns the approach velocity per robot (zero for the others)."""
    n = len(P)
    v = np.zeros((n, 2))
    if comm_range is None or speed <= 0 or not waiting.any():
        return v
    idx = waiting.nonzero()[0]
    d_own, k = target_tree.query(P[idx])
    sel, c, j, d_j = neighbours_to_targets(nb, P, Q, idx, k, n)
    if not len(sel):
        return v
    order = np.lexsort((j, d_j, c))                                         # per robot, the neighbour nearest q_k
    first = order[np.r_[True, c[order][1:] != c[order][:-1]]]
    holder_of = c[first]
    unheard = (nb.dist[sel][first] > comm_range) & (d_j[first] < d_own[holder_of])
    go = holder_of[unheard]
    if not len(go):
        return v
    robots = idx[go]
    to_target = Q[k[go]] - P[robots]
    v[robots] = speed * to_target / np.maximum(np.hypot(to_target[:, 0], to_target[:, 1]), 1e-12)[:, None]
    return v

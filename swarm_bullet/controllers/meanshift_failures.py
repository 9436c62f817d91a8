"""The mean-shift law beside failed robots (`MeanShiftParams.capture_past_failed`).

A failed robot stops where it is and stops broadcasting; its neighbours still sense its body
(`Sensed.active` is false for it: a neighbour in radio range that has gone silent). The paper's law
has no notion of it. Two things then go wrong near a dead robot that stopped between targets: its
avoidance push (16) holds a robot that is settling onto the next target 0.1 m off it for good, and
a target that its body covers (nearer than 2 r_body + clearance) can never be reached, yet the
nearest working robot keeps trying to capture it.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .meanshift_density import LivePairs


def drop_covered_targets(live: LivePairs, P: np.ndarray, Q: np.ndarray, active: np.ndarray, r_s: float,
                         reach: float) -> LivePairs:
    """The live pairs without the targets a failed neighbour's body covers: a failed robot that robot i
    senses (within r_s) is nearer q_k than `reach` (2 r_body + the bound's clearance), so no robot can
    come within the M2 tolerance of q_k; for robot i that target is taken (weight 0)."""
    failed = (~active).nonzero()[0]
    if not len(failed) or not len(live.robot):
        return live
    d, which = cKDTree(P[failed]).query(Q[live.target], distance_upper_bound=reach)
    hit = np.isfinite(d).nonzero()[0]
    if not len(hit):
        return live
    body = P[failed[which[hit]]] - P[live.robot[hit]]
    covered = np.zeros(len(live.robot), bool)
    covered[hit] = np.hypot(body[:, 0], body[:, 1]) <= r_s                 # a body i senses
    keep = (~covered).nonzero()[0]
    return LivePairs(*(None if a is None else a[keep] for a in live))

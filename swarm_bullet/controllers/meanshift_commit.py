"""Shift commitment for the mean-shift law's improved variant (`MeanShiftParams.shift_commit`).

The shift (a settled robot moves onto a free target along its hop gradient (8)) is decided afresh
every cycle, and the gradient depends on the neighbours' last hop counts, which can alternate from
one cycle to the next (a blocked robot that is blocked every other cycle). A robot 0.2-0.4 m off its
target then shifts in one cycle and captures its old target in the next, 0.2 m to and fro at v_max,
and its neighbours' roles flip with it: a two-cycle that never ends (seen with a 3 cm localisation
bias and with a 1.2 m radio on the dna). Committing to the shift breaks it.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .meanshift_density import LivePairs, holders_from_marks
from .meanshift_tables import Moves


def keep_shifting(live: LivePairs, w: np.ndarray, shift_goal_before: np.ndarray, goal: np.ndarray,
                  capturing: np.ndarray, shifting: np.ndarray, moves: Moves,
                  holder: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]) -> None:
    """A robot that shifted toward target k last cycle (`shift_goal_before`, -1: none), is not shifting
    this cycle and is not now capturing k itself, keeps moving onto k (recorded in `moves`) while k is
    still free in its view (a live pair of positive weight (15)) and no neighbour is nearer k
    (`holder(robots, targets, dist)`: meanshift.nearest_holder, asked only where `live.holder` leaves a doubt; else
    two robots equally near one target, one capturing and one committed to it, press on each other for good). Updates `goal`, `capturing`,
    `shifting` and `moves` in place."""
    ri = live.robot
    going = (shift_goal_before >= 0) & ~shifting & (goal != shift_goal_before)    # per robot: few
    if not len(ri) or not np.count_nonzero(going):
        return
    want = np.where(going, shift_goal_before, -1)[ri]
    cand = (want == live.target) & (w > 0)
    if not np.count_nonzero(cand):
        return
    first = cand.nonzero()[0]                       # one want per robot, each (robot, target) pair once: its only pair
    mark = np.zeros(len(first), np.int8) if live.holder is None else live.holder[first]   # +1 / -1: beyond doubt
    won = holders_from_marks(mark, lambda d: holder(ri[first[d]], live.target[first[d]], live.dist[first[d]]))
    first = first[won]
    robots = ri[first]
    moves.set(robots, live.offset[first])
    capturing[robots] = False
    shifting[robots] = True
    goal[robots] = live.target[first]

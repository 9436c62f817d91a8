"""Capture, shift and follow for the mean-shift law's "improved" variant (`MeanShiftParams.capture`,
`shift_angle`, `capture_unique`, `capture_gain`, `shift_follow`).

The paper's mean-shift term (14) approaches a free target exponentially and parks a robot between two
free targets of equal weight; these moves put a robot that is within the capture radius of a target
no nearer neighbour holds straight onto it, and let a settled robot step deeper along its hop gradient
(8) so that a vacancy walks toward the blocked robots (docs/controller.md, "Capture radius", "Shift").
"""

from __future__ import annotations

import functools
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from .meanshift_density import LivePairs, holders_from_marks
from .safety import as_complex
from .meanshift_tables import (
    NeighbourPairs,
    SensedTargets,
    first_where,
    Moves,
    heard_value,
    nearest_pair,
    nearest_target,
    neighbours_to_targets,
    run_firsts,
)

if TYPE_CHECKING:
    from .meanshift import MeanShiftParams

@functools.lru_cache(maxsize=8)
def cos_of_degrees(angle: float) -> float:
    """cos of an angle in degrees, as np.cos(np.radians(angle)) gives it (the shift's angle limit: the same
    few values every step)."""
    return float(np.cos(np.radians(angle)))


def capture_and_shift(live: LivePairs, w: np.ndarray, gnorm: np.ndarray, cos: np.ndarray, moves: Moves,
                      h_prev: np.ndarray, spacing: float, n: int, p: MeanShiftParams,
                      P: np.ndarray | None = None, Q: np.ndarray | None = None, nb: NeighbourPairs | None = None,
                      goal: np.ndarray | None = None, free: np.ndarray | None = None,
                      movable: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Capture (improved): a robot within the capture radius of a target that no nearer neighbour holds
    (a live pair) treats it as its own and goes straight onto it: no parking between two free targets,
    no flipping. Shift: a capturing robot with a blocked robot within reach (h_i < n) that sees a free
    target within shift_angle of its hop gradient (8) moves onto that one instead, so the vacancy walks
    toward the blocked robots. Both are recorded in `moves` (each robot later moves at the capture gain
    times q_k - p_i, capture_gains); returns ("capturing", "shifting") per robot.
    `capture_unique` (needs P, Q, nb): a robot captures only a target it is the nearest robot to
    (ties to the lower index). `goal`: if given, the target each capturing or shifting robot moves onto
    is written into it. `free`: (w > 0) & (dist > delta_1) per live pair, `movable`: (h_prev < n) & (gnorm > 0)
    per robot, if known."""
    capturing = np.zeros(n, bool)
    shifting = np.zeros(n, bool)
    if not p.capture:
        return capturing, shifting
    ri, td, oz = live.robot, live.dist, live.offset
    radius = p.capture_fraction * spacing if p.capture_fraction > 0 else p.delta_1
    own = td <= radius                                                      # (live pairs only: psi > 0)
    if np.count_nonzero(own):                                               # (a cheaper any())
        first = first_where(ri, own)                                        # the nearest such target
        if p.capture_unique:
            # a robot nearer q_k than (2 r_body + clearance) / 2 is its nearest robot: no pair is ever closer
            # than 2 r_body + clearance (pairwise bound); only the others are checked
            # (live.holder: +1 / -1 beyond doubt the nearest robot or not, from the density's sorted pairs)
            check = td[first] >= p.r_body + 0.5 * p.body_clearance
            mark = np.where(check, 0 if live.holder is None else live.holder[first], 1)   # 1: beyond doubt too
            win = holders_from_marks(mark, lambda d: nearest_holder(nb, P, Q, ri[first[d]], live.target[first[d]],
                                                                    td[first[d]], n))
            if np.count_nonzero(win) < len(win):
                first = first[win]
        robots = ri[first]
        moves.set(robots, oz[first])
        capturing[robots] = True
        if goal is not None:
            goal[robots] = live.target[first]
    if p.shift_angle > 0 and p.variant == "improved":
        shifter = capturing & ((h_prev < n) & (gnorm > 0) if movable is None else movable)   # per robot
        cand = ((w > 0) & (td > p.delta_1) if free is None else free) & shifter[ri]
        cand &= cos >= cos_of_degrees(p.shift_angle)
        if np.count_nonzero(cand):
            first = first_where(ri, cand)
            robots = ri[first]
            moves.set(robots, oz[first])
            capturing[robots] = False
            shifting[robots] = True
            if goal is not None:
                goal[robots] = live.target[first]
    return capturing, shifting


def nearest_holder(nb: NeighbourPairs, P: np.ndarray, Q: np.ndarray, robots: np.ndarray, targets: np.ndarray,
                   dist: np.ndarray, n: int) -> np.ndarray:
    """Per (robot i, target k) (one per robot): is no neighbour of i nearer q_k, or as near with a lower
    index? A robot at least as near q_k as i is within 2 ||q_k - p_i|| of i, so within r_s for a target
    in the capture radius: the neighbour pairs N_i hold every rival."""
    _, c, j, d_j = neighbours_to_targets(nb, P, Q, robots, targets, n)
    d_i = dist[c]
    beaten = (d_j < d_i - 1e-9) | ((np.abs(d_j - d_i) <= 1e-9) & (j < robots[c]))
    return np.bincount(c, weights=beaten, minlength=len(robots)) == 0


def capture_gains(nb: NeighbourPairs, n: int, p: MeanShiftParams, active: np.ndarray | None = None) -> Any:
    """The gain of the capture and shift moves: kappa_rho (14), or `capture_gain` for a robot with no
    neighbour within r_avoid (with one, avoidance (16) must still win against the pull onto a target that
    both robots are equally near, or the two press on each other for good). `active` (capture_past_failed):
    failed neighbours do not count (they cannot press)."""
    if p.capture_gain <= 0:
        return p.kappa_rho
    close = nb.dist < p.r_avoid
    if active is not None:
        close &= active[nb.j]
    crowded = np.zeros(n, bool)
    crowded[nb.i[close]] = True
    return np.where(crowded, p.kappa_rho, p.capture_gain)


def follow_shifts(P: np.ndarray, Q: np.ndarray, heard: NeighbourPairs, nb: NeighbourPairs, targets: SensedTargets,
                  shifting_before: np.ndarray, grad: np.ndarray, gnorm: np.ndarray, capturing: np.ndarray,
                  shifting: np.ndarray, moves: Moves, h_prev: np.ndarray, spacing: float,
                  n: int, p: MeanShiftParams, goal: np.ndarray | None = None, h_own: np.ndarray | None = None,
                  movable: np.ndarray | None = None) -> None:
    """`shift_follow` (improved): a settled robot that would shift (capturing, a blocked robot within reach,
    h_i < n) also moves onto an adjacent target (within 1.5 l) that a neighbour j broadcast last cycle it is
    leaving ("shifting") and is still on (j's nearest target, within the capture radius, with j the robot
    nearest it), if that
    target lies within shift_angle of its hop gradient (8). The robots of a strand then move up together,
    one hop per cycle, instead of each waiting until the target ahead looks free. Only a j whose broadcast
    hop count is above i's own is followed: h rises strictly along every chain of followers, so they
    cannot form a ring that circulates for good (seen in a maze). Updates `moves`, `capturing` and
    `shifting` in place; `shifting_before`: last cycle's "shifting" broadcasts; `nb`, `targets`: the sensed
    neighbour and target pairs; `h_prev`: the hop counts the neighbours broadcast, `h_own`: each robot's own last h_i
    (own_memory; None: h_prev); `movable`: (h_own < n) & (gnorm > 0) per robot, if known. The candidates start
    from the few shifting neighbours (a leaver heard by several robots is looked up once per pair)."""
    h_own = h_prev if h_own is None else h_own
    if not np.count_nonzero(shifting_before):
        return
    pairs = heard_value(shifting_before, heard.i, heard.j).nonzero()[0]    # j was leaving its target
    i, j = heard.i[pairs], heard.j[pairs]
    would = capturing & ~shifting & ((h_own < n) & (gnorm > 0) if movable is None else movable)   # i would shift ...
    ready = (would[i] & (heard_value(h_prev, i, j) > h_own[i])).nonzero()[0]   # ... h rises along a chain: no ring
    if not len(ready):
        return
    i, j = i[ready], j[ready]
    radius = p.capture_fraction * spacing if p.capture_fraction > 0 else p.delta_1
    mark = None                                                             # +1 / -1: beyond doubt
    if radius <= targets.r_s:                                               # read from the sensed pairs
        pair = nearest_pair(targets, j, n, radius)[j]                       # the target each leaver is on ...
        still = pair >= 0
        if not np.count_nonzero(still):
            return
        d_on, k_on = None, targets.target[pair]                             # (pair -1: never read below)
        if targets.holder is not None:
            mark = targets.holder[pair]
    else:
        d_on, k_on, _ = nearest_target(targets, P, j, n, radius)
        d_on, k_on = d_on[j], k_on[j]
        still = k_on >= 0
    still = holders_from_marks(np.where(still, 0 if mark is None else mark, -1),   # ... if it is its nearest robot
                               lambda on: nearest_holder(nb, P, Q, j[on], k_on[on],
                                                         targets.dist[pair[on]] if d_on is None else d_on[on], n))
    keep = still.nonzero()[0]
    i, k = i[keep], k_on[keep]
    o = as_complex(Q)[k] - as_complex(P)[i]                                 # q_k - p_i
    d = np.hypot(o.real, o.imag)
    g = as_complex(grad)[i]
    cos = (o.real * g.real + o.imag * g.imag) / np.maximum(gnorm[i] * d, 1e-12)
    ok = ((d > p.delta_1) & (d <= min(1.5 * spacing + 1e-9, p.r_s))
          & (cos >= cos_of_degrees(p.shift_angle))).nonzero()[0]
    if not len(ok):
        return
    ok = ok[np.lexsort((d[ok], i[ok]))]                                     # per robot, the nearest such target
    first = ok[run_firsts(i[ok])]
    robots = i[first]
    moves.set(robots, o[first])
    capturing[robots] = False
    shifting[robots] = True
    if goal is not None:
        goal[robots] = k[first]


def hold_on_target(moves: Moves, capturing: np.ndarray, shifting: np.ndarray, radius: float) -> None:
    """`hold_radius` (improved): a robot that captures its own target (not a shift) and is already within
    `radius` of it gets the offset 0, so its capture move (and, with no neighbour within r_avoid and no
    escape, its whole command (11)) is 0. A goal tolerance, as a real robot's navigation stack has: a
    wheeled robot otherwise turns a sideways error of a centimetre into a spin in place round its target
    (diff_drive.unicycle_commands, the spiral), for as long as the formation stands. A held robot stands
    up to `radius` off its target, so with the hold every robot counts targets only within r_s - radius
    (`targets_past_holds`, `hold_target_range`)."""
    settled = np.flatnonzero(capturing & ~shifting & moves.moved)
    if len(settled):
        near = np.abs(moves.offset[settled]) <= radius
        moves.offset[settled[near]] = 0.0


def targets_past_holds(ri: np.ndarray, tk: np.ndarray, td: np.ndarray, r_s: float, radius: float
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`hold_radius`: the (robot, target, distance) entries of Q_i (3) kept within r_s - `radius` of the robot.
    A robot held up to `radius` off its target is then within r_s of every robot that counts that target,
    so none of them sees the target without the robot on it. Over the full r_s, a robot that sees a target
    in the last `radius` of its range may not sense the robot held on it: it takes the target for free
    (weight > 0 in (15): not blocked), heads for it and reports it as a vacancy, fresh every cycle, for as
    long as both stand still; the robots beyond r_s of that target follow the report, those within r_s
    see it taken and follow another one, and a group of blocked robots escaping both ways stops at the
    pairwise bound (17)-(18) for good (docs/controller.md, "A goal tolerance on the target")."""
    keep = (td <= r_s - radius).nonzero()[0]
    return ri[keep], tk[keep], td[keep]


@functools.lru_cache(maxsize=8)
def hold_target_range(p: MeanShiftParams) -> MeanShiftParams:
    """`p` with r_s = r_s - hold_radius, for the stages that read r_s as the range over which a robot sees
    targets (the vacancy relay's "a vacancy inside i's own range", `vacancy_skip_seen`): with the hold, the
    range of `targets_past_holds`."""
    return replace(p, r_s=p.r_s - p.hold_radius)

"""Spreading stuck robots over the vacancies (`MeanShiftParams.vacancy_claims`, improved variant).

The vacancy relay (meanshift_vacancy) hands every robot the freshest report it hears, which is the
vacancy fewest hops away: every stuck robot of a crowd then flies to the same free target, one of them
takes it and the others must find another. Here a robot treats a vacancy as *claimed* when it heard,
last cycle, a neighbour that was escaping toward that vacancy (its "escaping" flag and its report) and
is nearer to it than itself. A robot whose report names a vacancy claimed ahead of it takes instead the
freshest report of a heard neighbour that names another vacancy, one it does not see claimed, one not
inside its own range (it would see that one itself) and one younger than the TTL; with none, it keeps its
report. It then broadcasts the report it took, so the robots behind it are routed to the other vacancy too.

Only what the robot hears is used: its neighbours' broadcasts of the previous cycle ("escaping", the
vacancy reports), read over the heard pairs, and the positions it senses.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from .meanshift_tables import NeighbourPairs, first_where, nearest_target, neighbours_to_targets, run_firsts
from .meanshift_vacancy import VacancyReports
from .safety import as_complex


def claimed_ahead(P: np.ndarray, heard: NeighbourPairs, escaping_before: np.ndarray, target_before: np.ndarray,
                  Q: np.ndarray, m: int) -> np.ndarray:
    """The sorted keys i m + k of every (robot i, vacancy k) such that i heard a neighbour c escaping toward
    target k last cycle (`target_before[c]` = k, -1: no report) that is nearer q_k than i."""
    pairs = (escaping_before[heard.j] & (target_before[heard.j] >= 0)).nonzero()[0]
    i, c = heard.i[pairs], heard.j[pairs]
    k = target_before[c]
    to_c, to_i = Q[k] - P[c], Q[k] - P[i]
    ahead = np.einsum("ij,ij->i", to_c, to_c) < np.einsum("ij,ij->i", to_i, to_i)
    return np.unique(i[ahead] * m + k[ahead])


def report_targets(at: np.ndarray, tree: Any) -> np.ndarray:
    """The target index each report names (its location is a copy of that target's), -1 for none."""
    k = np.full(len(at), -1, np.int64)
    known = np.isfinite(at[:, 0]).nonzero()[0]
    if len(known):
        d, idx = tree.query(at[known])
        exact = d < 1e-9
        k[known[exact]] = idx[exact]
    return k


def spread_claims(reports: VacancyReports, P: np.ndarray, heard: NeighbourPairs, state: Any, t_now: float,
                  n: int, ttl: float, own_range: float) -> VacancyReports:
    """`vacancy_claims`: this cycle's reports, with every robot whose report names a vacancy claimed ahead of
    it (`claimed_ahead`) switched to the freshest unclaimed report a neighbour broadcast (then the fewest hops,
    then the lowest index), one hop older. Robots that see a vacancy themselves (hop 0) keep theirs."""
    if not np.count_nonzero(state.escaping) or not len(heard.i):
        return reports
    tree = state.target_tree
    Q, m = tree.data, len(tree.data)
    before = report_targets(state.vacancy_at, tree)
    claims = claimed_ahead(P, heard, state.escaping, before, Q, m)
    if not len(claims):
        return reports
    mine = report_targets(reports.at, tree)
    relayed = (reports.hop > 0) & (mine >= 0)
    switch = np.zeros(n, bool)
    switch[relayed] = np.isin(np.arange(n)[relayed] * m + mine[relayed], claims, assume_unique=False)
    if not np.count_nonzero(switch):
        return reports
    sel = switch[heard.i].nonzero()[0]                                      # the pairs of the robots that switch
    i, j = heard.i[sel], heard.j[sel]
    k = before[j]
    ok = (k >= 0) & (k != mine[i]) & (state.vacancy_stamp[j] >= t_now - ttl - 1e-9)
    i, j, k = i[ok], j[ok], k[ok]
    to = Q[k] - P[i]
    ok = (np.einsum("ij,ij->i", to, to) > own_range * own_range) & ~np.isin(i * m + k, claims)
    i, j = i[ok], j[ok]
    if not len(i):
        return reports
    order = np.lexsort((j, state.vacancy_hop[j], -state.vacancy_stamp[j], i))   # freshest, fewest hops, lowest j
    first = order[run_firsts(i[order])]
    robot, src = i[first], j[first]
    hop, stamp, at_z = reports.hop.copy(), reports.stamp.copy(), reports.at_z.copy()
    hop[robot] = np.minimum(state.vacancy_hop[src] + 1, n)
    stamp[robot] = state.vacancy_stamp[src]
    at_z[robot] = as_complex(state.vacancy_at)[src]
    return VacancyReports(hop, at_z.view(float).reshape(n, 2), stamp, at_z)


def hull_depths(Q: np.ndarray) -> np.ndarray:
    """Each target's distance (m) inside the convex hull of the target set: how deep an arriving robot, which
    comes from outside, must go to reach it. Every robot knows Q (Algorithm 1's input), so every robot
    computes the same static depths. Fewer than three targets, or all on a line: every depth 0."""
    from scipy.spatial import ConvexHull, QhullError

    Q = np.asarray(Q, dtype=float)
    if len(Q) < 3:
        return np.zeros(len(Q))
    try:
        hull = ConvexHull(Q)
    except QhullError:
        return np.zeros(len(Q))
    # each facet: unit normal a, offset b with a . x + b <= 0 inside; the depth is the nearest facet's distance
    inside = -(Q @ hull.equations[:, :2].T + hull.equations[:, 2])
    return np.maximum(inside.min(axis=1), 0.0)


def prefer_deep(live: Any, depth: np.ndarray, movable: np.ndarray, slack: float) -> Any:
    """`deep_first`: for each `movable` robot, its live pairs (meanshift_density.LivePairs) without the targets
    more than `slack` m shallower (`depth`, per target) than the deepest target among them, so a robot that
    arrives takes a target deep in the shape and leaves the shallow ones, which it would pass on the way, to
    the robots behind it. The pairs of the other robots are kept."""
    ri = live.robot
    if not len(ri) or not np.count_nonzero(movable):
        return live
    d = depth[live.target]
    deepest = np.full(len(movable), -np.inf)
    np.maximum.at(deepest, ri, d)
    keep = (~movable[ri] | (d >= deepest[ri] - slack)).nonzero()[0]
    if len(keep) == len(ri):
        return live
    return type(live)(*(None if a is None else a[keep] for a in live))


def wait_for_shifts(escape: np.ndarray, blocked: np.ndarray, heard: NeighbourPairs, shifting_before: np.ndarray,
                    within: float) -> np.ndarray:
    """`shift_wait`: a blocked robot (targets in view, every weight 0) that heard a neighbour within `within` m
    shifting last cycle (a shift chain is bringing a vacancy to it) does not fly off toward its vacancy report
    this cycle (its escape velocity is set to 0): the target the shift frees is next to it."""
    pairs = (shifting_before[heard.j] & (heard.dist <= within)).nonzero()[0]
    if not len(pairs):
        return escape
    near = np.zeros(len(escape), bool)
    near[heard.i[pairs]] = True
    wait = (near & blocked).nonzero()[0]
    if len(wait):
        escape = escape.copy()
        escape[wait] = 0.0
    return escape


def gains_past_settled(nb: NeighbourPairs, n: int, capture_gain: float, kappa_rho: float, r_avoid: float,
                       capturing_before: np.ndarray, active: np.ndarray | None = None) -> np.ndarray:
    """`gain_past_settled`: the gain of the capture and shift moves (meanshift_capture.capture_gains) with only
    the neighbours within r_avoid that were not capturing last cycle (their broadcast) counting as crowding: a
    settled neighbour holds its own target, at least one target spacing from the one the robot goes to, so the
    two cannot end pressed on each other. A robot squeezing in between settled robots so keeps the high gain
    instead of the exponential approach at kappa_rho. `active`: failed neighbours do not count either."""
    close = (nb.dist < r_avoid) & ~capturing_before[nb.j]
    if active is not None:
        close &= active[nb.j]
    crowded = np.zeros(n, bool)
    crowded[nb.i[close]] = True
    return np.where(crowded, kappa_rho, capture_gain)


def unsettled_ahead(live: Any, free: np.ndarray, cand: np.ndarray, nb: NeighbourPairs, P: np.ndarray, Q: np.ndarray,
                    settled_before: np.ndarray, n: int) -> np.ndarray:
    """`shift_nearest` = "unsettled": the free-target mask without each robot's first candidate pair (i, k) of
    `cand` (the one its shift would take) when a neighbour that was not settled last cycle (neither capturing
    nor shifting, as it broadcast) is nearer q_k than i: that robot is coming for the vacancy itself."""
    first = first_where(live.robot, free & cand)
    if not len(first):
        return free
    robots, targets = live.robot[first], live.target[first]
    _, c, j, d_j = neighbours_to_targets(nb, P, Q, robots, targets, n)
    beaten = (d_j < live.dist[first][c]) & ~settled_before[j]
    lost = np.bincount(c, weights=beaten, minlength=len(first)) > 0
    out = free.copy()
    out[first[lost]] = False
    return out


def nearest_shift_targets(live: Any, free: np.ndarray, cand: np.ndarray,
                          holder: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]) -> np.ndarray:
    """`shift_nearest`: the free-target mask (per live pair) the shift may use, without the pairs (i, k) among
    `cand` for which robot i is not the nearest robot to q_k (ties to the lower index): a robot that is not
    settled and is nearer that vacancy takes it itself, and a shift onto it would only move the vacancy away
    from it. `live.holder` marks settle most pairs beyond doubt; `holder(robots, targets, dist)`
    (meanshift_capture.nearest_holder) decides the rest."""
    check = (free & cand).nonzero()[0]
    if not len(check):
        return free
    if live.holder is None:
        won, doubt = np.zeros(len(check), bool), np.arange(len(check))
    else:
        mark = live.holder[check]
        won, doubt = mark > 0, (mark == 0).nonzero()[0]
    if len(doubt):
        won[doubt] = holder(live.robot[check[doubt]], live.target[check[doubt]], live.dist[check[doubt]])
    out = free.copy()
    out[check[~won]] = False
    return out


def brisk_mean_shift(mean_shift: np.ndarray, moving: np.ndarray, speed: float) -> np.ndarray:
    """`mean_shift_floor`: the mean-shift velocity (14) of the `moving` robots (some weight positive, not going
    straight onto a target) raised to at least `speed` along its own direction: (14) slows a robot
    exponentially as it nears the weighted mean of the free targets it sees; the capture takes over within the
    capture radius anyway."""
    idx = moving.nonzero()[0]
    if not len(idx):
        return mean_shift
    v = mean_shift[idx]
    s = np.hypot(v[:, 0], v[:, 1])
    slow = (s > 1e-9) & (s < speed)
    out = mean_shift.copy()
    out[idx[slow]] = v[slow] * (speed / s[slow])[:, None]
    return out


def step_into_shifts(escape: np.ndarray, blocked: np.ndarray, P: np.ndarray, Q: np.ndarray, heard: NeighbourPairs,
                     targets: Any, shifting_before: np.ndarray, radius: float, reach: float, speed: float
                     ) -> np.ndarray:
    """`shift_step_in`: a blocked robot (targets in view, every weight 0) that heard a neighbour j shifting last
    cycle heads at `speed` for the target j is leaving (j's nearest target, within the capture `radius` of j)
    if that target is within `reach` of it, instead of for its vacancy report: the shift frees that target
    for it, next to it. With several such targets, the nearest."""
    n = len(P)
    pairs = (shifting_before[heard.j] & blocked[heard.i]).nonzero()[0]
    if not len(pairs):
        return escape
    i, j = heard.i[pairs], heard.j[pairs]
    _, k_on, _ = nearest_target(targets, P, j, n, radius)
    k = k_on[j]
    ok = (k >= 0).nonzero()[0]
    i, k = i[ok], k[ok]
    to = Q[k] - P[i]
    d = np.hypot(to[:, 0], to[:, 1])
    ok = ((d <= reach) & (d > 1e-9)).nonzero()[0]
    if not len(ok):
        return escape
    ok = ok[np.lexsort((d[ok], i[ok]))]
    first = ok[run_firsts(i[ok])]
    out = escape.copy()
    out[i[first]] = speed * to[first] / d[first][:, None]
    return out


def wait_for_far_vacancies(escape: np.ndarray, blocked: np.ndarray, vacancy_hop: np.ndarray, hops: int
                           ) -> np.ndarray:
    """`escape_hops`: a blocked robot (targets in view, every weight 0) whose vacancy report is more than `hops`
    relays old does not fly off toward it (its escape velocity is set to 0). Its hop count 0 (7) spreads a
    gradient (8) over every robot the report came through, and the settled robots shift the vacancy down that
    gradient, one target per cycle, toward where the blocked robot stands; a robot flying to a report that is
    many cycles old chases a vacancy that has moved toward where it was."""
    wait = (blocked & (vacancy_hop > hops)).nonzero()[0]
    if not len(wait):
        return escape
    out = escape.copy()
    out[wait] = 0.0
    return out


def escape_along_relay(escape: np.ndarray, P: np.ndarray, reports: VacancyReports, heard: NeighbourPairs,
                       vacancy_hop_before: np.ndarray, vacancy_at_before: np.ndarray, hops: int, speed: float
                       ) -> np.ndarray:
    """`escape_relay_hops`: an escaping robot whose report is more than `hops` relays old heads, at `speed`,
    along the relay chain instead of straight at the vacancy: toward the mean direction of the heard
    neighbours that broadcast the same vacancy with the fewest hops last cycle (a gradient of the vacancy's
    hop field, as (8) is of the blocked robots'). A shift chain brings a vacancy along the same chain of
    robots, so the two meet, where a robot flying straight to a report many cycles old misses it."""
    moving = (escape[:, 0] != 0) | (escape[:, 1] != 0)
    far = moving & (reports.hop > hops)
    pairs = far[heard.i].nonzero()[0]
    if not len(pairs):
        return escape
    i, j = heard.i[pairs], heard.j[pairs]
    same = (np.abs(as_complex(vacancy_at_before)[j] - reports.at_z[i]) < 1e-9).nonzero()[0]
    i, j = i[same], j[same]
    if not len(i):
        return escape
    h = vacancy_hop_before[j]
    h_min = np.full(len(P), np.iinfo(np.int64).max)
    np.minimum.at(h_min, i, h)
    on = (h == h_min[i]).nonzero()[0]
    i, j = i[on], j[on]
    o = as_complex(P)[j] - as_complex(P)[i]
    u = o / np.maximum(np.abs(o), 1e-12)
    g = np.bincount(i, weights=u.real, minlength=len(P)) + 1j * np.bincount(i, weights=u.imag, minlength=len(P))
    robots = np.unique(i)
    g = g[robots]
    ok = np.abs(g) > 1e-9
    robots, g = robots[ok], g[ok]
    out = escape.copy()
    out[robots] = speed * (g / np.abs(g)).view(float).reshape(-1, 2) if len(robots) else out[robots]
    return out


def wait_while_closing(escape: np.ndarray, blocked: np.ndarray, hop_now: np.ndarray, hop_before: np.ndarray
                       ) -> np.ndarray:
    """`escape_waits_closing`: a blocked robot whose vacancy report is fewer relays away than its own report of
    the last cycle (a shift chain is bringing the vacancy toward it) does not fly this cycle; it flies as soon
    as the count stops falling (the chain has stalled, or the vacancy is gone)."""
    wait = (blocked & (hop_now < hop_before)).nonzero()[0]
    if not len(wait):
        return escape
    out = escape.copy()
    out[wait] = 0.0
    return out


def remember_taken(seen_taken: np.ndarray, sensed_robot: np.ndarray, sensed_target: np.ndarray, live: Any,
                   free: np.ndarray, t_now: float) -> np.ndarray:
    """`explore_memory`: each robot's own memory of when it last saw each target taken, (n, m), -inf for never:
    every target in its view this cycle (`sensed_robot`, `sensed_target`: Q_i) that is not free in its view
    (`free`, per live pair) is stamped now, every free one is cleared."""
    mem = seen_taken.copy()
    mem[sensed_robot, sensed_target] = t_now
    f = free.nonzero()[0]
    mem[live.robot[f], live.target[f]] = -np.inf
    return mem


def explore_unseen(escape: np.ndarray, stuck: np.ndarray, has_report: np.ndarray, P: np.ndarray, Q: np.ndarray,
                   seen_taken: np.ndarray, t_now: float, memory: float, speed: float) -> np.ndarray:
    """`explore_memory`: a stuck robot (no positive weight, or no target in view) that holds no vacancy report
    heads at `speed` for the nearest target of Q (known to every robot) that it has not seen taken in the last
    `memory` s, instead of waiting for a report: in a maze a report needs one cycle per relay along the
    corridors, and a vacancy 200 relays away reaches a robot 20 s after it was seen. With none, it waits."""
    robots = (stuck & ~has_report).nonzero()[0]
    if not len(robots):
        return escape
    recent = seen_taken[robots] >= t_now - memory                          # (few, m)
    d2 = ((Q[None, :, :] - P[robots][:, None, :]) ** 2).sum(axis=2)
    d2[recent] = np.inf
    k = d2.argmin(axis=1)
    ok = np.isfinite(d2[np.arange(len(robots)), k]).nonzero()[0]
    if not len(ok):
        return escape
    robots, k = robots[ok], k[ok]
    to = Q[k] - P[robots]
    out = escape.copy()
    out[robots] = speed * to / np.maximum(np.hypot(to[:, 0], to[:, 1]), 1e-12)[:, None]
    return out

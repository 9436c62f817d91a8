"""Target-flow prototypes of the mean-shift law's improved variant: four ways to send stuck robots to
vacancies faster, each its own `MeanShiftParams` field, all off by default (measured in docs/controller.md,
"Target flow: prototypes that did not win").

- `vacancy_claims` (`spread_claims`): the vacancy relay (meanshift_vacancy) hands every robot the freshest
  report it hears, the vacancy fewest relays away, so a crowd of stuck robots flies to one free target. A
  robot treats a vacancy as claimed when it heard, last cycle, a neighbour escaping toward it (its
  "escaping" flag and its report) that is nearer to it; a robot whose report names a vacancy claimed ahead
  of it takes instead the freshest report a heard neighbour broadcast for another vacancy, and broadcasts
  that, so the robots behind it are routed there too.
- `vacancy_poison` (`taken_notices`, `poison_reports`): a robot that hears a report of a vacancy inside
  its own range that it sees taken broadcasts a "taken" notice (location, time), relayed like a report;
  a robot's relayed report of that vacancy seen free before the notice is replaced by another heard
  report, or dropped. A filled vacancy's report otherwise keeps circulating, fresher than the report of
  a live vacancy many relays away (the "stamped" relay adopts the freshest), until the TTL.
- `escape_waits_closing` (`wait_while_closing`): a blocked robot whose report comes nearer by a relay each
  cycle (a shift chain is bringing the vacancy down its hop gradient (8)) stays where it is instead of
  flying to where the vacancy was when it was seen.
- `explore_memory` (`remember_taken`, `explore_unseen`): a stuck robot with no report heads for the nearest
  target of Q it has not seen taken lately, from its own memory of what it sensed, instead of waiting for a
  report that needs one cycle per relay. `explore_unheard`: the same, only with a radio shorter than r_s.

Only what the paper's robots have is used: the neighbours' broadcasts of the previous cycle read over the
heard pairs, the positions and targets sensed within r_s, the target set Q every robot is given, and the
robot's own memory (not a broadcast).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .meanshift_tables import NeighbourPairs, run_firsts
from .meanshift_vacancy import VacancyReports
from .safety import as_complex

if TYPE_CHECKING:
    from .meanshift import MeanShiftParams


def flow_escape(escape: np.ndarray, reports: VacancyReports, hop_before: np.ndarray, blocked: np.ndarray,
                stuck: np.ndarray, P: np.ndarray, Q: np.ndarray, seen_taken: np.ndarray | None, t_now: float,
                p: MeanShiftParams) -> np.ndarray:
    """The escape velocity with `escape_waits_closing` and `explore_memory` applied (each only when on):
    `hop_before`, the robot's own report's relay count of the last cycle; `blocked`, targets in view and every
    weight 0; `stuck`, the robots the escape is for; `seen_taken`, this cycle's memory (remember_taken)."""
    if p.escape_waits_closing > 0:
        escape = wait_while_closing(escape, blocked & (reports.hop >= p.escape_waits_closing), reports.hop,
                                    hop_before)
    if seen_taken is not None:                                              # explore_memory or explore_unheard
        escape = explore_unseen(escape, stuck, np.isfinite(reports.at_z.real), P, Q, seen_taken, t_now,
                                p.explore_memory if p.explore_memory > 0 else p.explore_unheard, p.vacancy_speed)
    return escape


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
    it (`claimed_ahead`) switched to the freshest unclaimed report a neighbour broadcast (`switch_reports`).
    Robots that see a vacancy themselves (hop 0) keep theirs."""
    if not np.count_nonzero(state.escaping) or not len(heard.i):
        return reports
    tree = state.target_tree
    m = len(tree.data)
    before = report_targets(state.vacancy_at, tree)
    claims = claimed_ahead(P, heard, state.escaping, before, tree.data, m)
    if not len(claims):
        return reports
    mine = report_targets(reports.at, tree)
    relayed = ((reports.hop > 0) & (mine >= 0)).nonzero()[0]
    switch = np.zeros(n, bool)
    switch[relayed] = np.isin(relayed * m + mine[relayed], claims)
    return switch_reports(reports, switch, lambda i, k: np.isin(i * m + k, claims), before, mine, P, heard, state,
                          t_now, n, ttl, own_range, drop=False)


def switch_reports(reports: VacancyReports, switch: np.ndarray, excluded: Any, before: np.ndarray, mine: np.ndarray,
                   P: np.ndarray, heard: NeighbourPairs, state: Any, t_now: float, n: int, ttl: float, own_range: float,
                   drop: bool) -> VacancyReports:
    """The reports with each robot in `switch` given the freshest report a heard neighbour broadcast last cycle
    (then the fewest hops, then the lowest index), one hop older, among those that name another target than
    its own report, are younger than `ttl`, lie outside its own range (it would see that vacancy itself) and
    are not `excluded(robot, target)`. A robot with no such report keeps its own, or with `drop` has none.
    `before`, `mine`: the target each broadcast report of last cycle and each report of this cycle names
    (report_targets)."""
    if not np.count_nonzero(switch):
        return reports
    tree = state.target_tree
    sel = switch[heard.i].nonzero()[0]                                      # the pairs of the robots that switch
    i, j = heard.i[sel], heard.j[sel]
    k = before[j]
    ok = (k >= 0) & (k != mine[i]) & (state.vacancy_stamp[j] >= t_now - ttl - 1e-9)
    i, j, k = i[ok], j[ok], k[ok]
    to = tree.data[k] - P[i]
    ok = (np.einsum("ij,ij->i", to, to) > own_range * own_range) & ~excluded(i, k)
    i, j = i[ok], j[ok]
    hop, stamp, at_z = reports.hop.copy(), reports.stamp.copy(), reports.at_z.copy()
    if drop:
        hop[switch], stamp[switch], at_z[switch] = n, -np.inf, complex(np.nan, np.nan)
    if len(i):
        order = np.lexsort((j, state.vacancy_hop[j], -state.vacancy_stamp[j], i))
        first = order[run_firsts(i[order])]
        robot, src = i[first], j[first]
        hop[robot] = np.minimum(state.vacancy_hop[src] + 1, n)
        stamp[robot] = state.vacancy_stamp[src]
        at_z[robot] = as_complex(state.vacancy_at)[src]
    return VacancyReports(hop, at_z.view(float).reshape(n, 2), stamp, at_z)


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


def taken_notices(P: np.ndarray, heard: NeighbourPairs, state: Any, live: Any, free: np.ndarray, t_now: float,
                  n: int, ttl: float, own_range: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """`vacancy_poison`: each robot's "taken" notice this cycle, (location x + iy, time; nan / -inf: none). A
    robot that heard a neighbour report a vacancy inside its own range that it does not see free (it sees it
    taken) issues one, stamped now; else it relays the freshest notice it heard (last cycle's broadcasts),
    or keeps its own, until it is older than `ttl`."""
    tree = state.target_tree
    m = len(tree.data)
    z = as_complex(P)
    at_j = as_complex(state.vacancy_at)[heard.j]
    to = at_j - z[heard.i]
    inside = (to.real * to.real + to.imag * to.imag <= own_range * own_range).nonzero()[0]   # nan: outside
    k = report_targets(state.vacancy_at, tree)[heard.j[inside]]
    free_keys = live.robot[free] * m + live.target[free]
    taken = (k >= 0) & ~np.isin(heard.i[inside] * m + k, free_keys)
    at = np.full(n, complex(np.nan, np.nan))
    stamp = np.full(n, -np.inf)
    prev_at = as_complex(state.taken_at) if state.taken_at is not None else at.copy()
    prev_stamp = state.taken_stamp if state.taken_stamp is not None else stamp.copy()
    heard_stamp = np.full(n, -np.inf)
    np.maximum.at(heard_stamp, heard.i, prev_stamp[heard.j])
    win = (prev_stamp[heard.j] == heard_stamp[heard.i]) & np.isfinite(prev_stamp[heard.j])
    at[heard.i[win]] = prev_at[heard.j[win]]
    stamp[heard.i[win]] = prev_stamp[heard.j[win]]
    keep_own = prev_stamp > stamp                                           # one's own notice, if fresher
    at[keep_own], stamp[keep_own] = prev_at[keep_own], prev_stamp[keep_own]
    mine = heard.i[inside[taken]]
    at[mine] = at_j[inside[taken]]
    stamp[mine] = t_now
    old = stamp < t_now - ttl - 1e-9
    at[old], stamp[old] = complex(np.nan, np.nan), -np.inf
    return at, stamp


def flow_observations(P: np.ndarray, heard: NeighbourPairs, state: Any, sensed_robot: np.ndarray,
                      sensed_target: np.ndarray, live: Any, free: np.ndarray, sensed: Any, n: int, p: Any
                      ) -> tuple[np.ndarray | None, tuple | None]:
    """This cycle's memory of taken targets (`explore_memory`, `remember_taken`; `explore_unheard` starts it at
    the first cycle with a radio shorter than r_s) and "taken" notices (`vacancy_poison`, `taken_notices`); None
    for a prototype that is off."""
    t_now, memory = float(sensed.t), state.seen_taken
    if memory is None and p.explore_unheard > 0 and sensed.comm_range is not None and sensed.comm_range < p.r_s:
        memory = np.full((n, len(state.target_tree.data)), -np.inf)          # never seen taken
    seen = None if memory is None else remember_taken(memory, sensed_robot, sensed_target, live, free, t_now)
    notices = taken_notices(P, heard, state, live, free, t_now, n, p.vacancy_ttl,
                            p.r_s) if p.vacancy_poison and p.vacancy_speed > 0 else None
    return seen, notices


def notice_fields(notices: tuple | None, n: int) -> dict:
    """The state fields of this cycle's "taken" notices (`taken_notices`; None: vacancy_poison is off)."""
    if notices is None:
        return {}
    return {"taken_at": notices[0].view(float).reshape(n, 2), "taken_stamp": notices[1]}


def poison_reports(reports: VacancyReports, taken_at: np.ndarray, taken_stamp: np.ndarray, P: np.ndarray,
                   heard: NeighbourPairs, state: Any, t_now: float, n: int, ttl: float, own_range: float
                   ) -> VacancyReports:
    """`vacancy_poison`: a relayed report of a vacancy that the robot's "taken" notice names, seen free before
    the notice was issued, is replaced by the freshest other report a neighbour broadcast that no notice of
    its own names (`switch_reports`), or dropped: a filled vacancy's report otherwise travels on around the
    robots, looks fresher than the report of a live vacancy many relays away, and leaves robots that see the
    filled one taken without any report until the TTL ends it."""
    dead = (reports.hop > 0) & (np.abs(reports.at_z - taken_at) < 1e-9) & (reports.stamp < taken_stamp)
    if not np.count_nonzero(dead):
        return reports
    tree = state.target_tree
    q = as_complex(tree.data)
    return switch_reports(reports, dead, lambda i, k: np.abs(q[k] - taken_at[i]) < 1e-9,
                          report_targets(state.vacancy_at, tree), report_targets(reports.at, tree), P, heard, state,
                          t_now, n, ttl, own_range, drop=True)

"""The vacancy relay of the mean-shift law's "improved" variant (`MeanShiftParams.vacancy_speed` > 0).

A robot that sees a free target reports it (hop 0, its location, the time it saw it); the others relay
a neighbour's report one hop per control cycle (distance-vector style, from the previous cycle's
broadcasts). A robot whose weights (15) are all zero ("stuck") heads for the reported vacancy, and an
escaping robot slides round neighbours that are capturing a target instead of pushing them off it.
The paper's own hop term (8)-(10) only tells a blocked robot's neighbours which way not to go; this
brings a blocked robot to a vacancy that is several sensing ranges away.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .meanshift_density import LivePairs
from .meanshift_tables import NeighbourPairs, first_where
from .safety import as_complex, columns, filled

if TYPE_CHECKING:
    from .meanshift import MeanShiftParams, MeanShiftState


class VacancyReports(NamedTuple):
    """What each robot broadcasts about the nearest vacancy it knows of (this cycle)."""

    hop: np.ndarray         # (n,) int: hops to the robot that sees it (0: sees it itself; n: none known)
    at: np.ndarray          # (n, 2) its location (nan: none known); a view of `at_z`
    stamp: np.ndarray       # (n,) time it was last seen free (-inf: none known)
    at_z: np.ndarray        # (n,) the same locations as complex x + iy


def relay_keys(ci: np.ndarray, cj: np.ndarray, n: int, hop: np.ndarray, stamp: np.ndarray | None = None,
               own: tuple[np.ndarray, np.ndarray] | None = None, seen: np.ndarray | None = None,
               own_seen: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    """`freshest_relay`'s winner per robot as its key hop (n + 1) + index ((n + 1)^2: no candidate; the own
    report's index is i, a neighbour's j), and the freshest stamp per robot (None without `stamp`).
    Two group extrema instead of a sort: the key orders by (hop, index) exactly, and names the winner."""
    robot_key = hop * (n + 1) + np.arange(n)                               # robot j's report as a candidate
    key = robot_key[cj]
    none = (n + 1) ** 2                                                     # above every key: hop <= n, j < n
    freshest = best = None
    if own is not None:                                                     # the own report ranks as i (without
        best = robot_key if own[0] is hop else own[0] * (n + 1) + np.arange(n)   # faults, it is the broadcast)
        if own_seen is not None:
            np.putmask(best, own_seen, none)
    if stamp is not None:
        s = stamp[cj]                                                       # (a fresh array)
        if seen is not None:
            np.putmask(s, seen, -np.inf)
        if own is not None:
            s_own = np.array(own[1], dtype=float) if own_seen is None else np.where(own_seen, -np.inf, own[1])
            freshest = s_own.copy()
            np.maximum.at(freshest, ci, s)
            np.putmask(best, s_own != freshest, none)
        else:
            freshest = filled(n, -np.inf)
            np.maximum.at(freshest, ci, s)
        alive = (s == freshest[ci]).nonzero()[0]
        ci, key = ci[alive], key[alive]
    if best is None:
        best = filled(n, none, np.int64)
    np.minimum.at(best, ci, key)
    return best, freshest


def freshest_relay(ci: np.ndarray, cj: np.ndarray, n: int, hop: np.ndarray, stamp: np.ndarray | None = None,
                   own: tuple[np.ndarray, np.ndarray] | None = None, seen: np.ndarray | None = None,
                   own_seen: np.ndarray | None = None, with_stamp: bool = False):
    """Per robot i, the relay candidate whose vacancy report wins: the freshest `stamp` (if given), then the
    fewest `hop`s, then the lowest index; -1 for a robot with no candidate. The candidates are the neighbours
    j over the pairs (ci, cj) (i != j, each j at most once per i), read at `hop[j]`, `stamp[j]`, and with
    `own` = (hop, stamp) per robot each robot's own report (`vacancy_memory`): it ranks as i (i is never
    its own neighbour) and is returned as n + i (`relay_keys`). `seen` (per pair, with `stamp`): the report
    counts as stamp -inf, so it can win only where every candidate's stamp is -inf, which is no report at all;
    `own_seen` (per robot): the own report is no candidate. `with_stamp`: also return each robot's freshest
    stamp (-inf: none)."""
    best, freshest = relay_keys(ci, cj, n, hop, stamp, own, seen, own_seen)
    won = np.where(best < (n + 1) ** 2, best % (n + 1), -1)
    if own is not None:
        robots = np.arange(n)
        won = np.where(won == robots, won + n, won)                         # i itself: its own report
    return (won, freshest) if with_stamp else won


def vacancy_relay(P: np.ndarray, Q: np.ndarray, live: LivePairs, w: np.ndarray, state: MeanShiftState,
                  heard: NeighbourPairs, t_now: float, n: int, p: MeanShiftParams,
                  own: VacancyReports | None = None, free: np.ndarray | None = None) -> VacancyReports:
    """This cycle's vacancy reports: a robot that sees a vacancy (a target in range with positive weight
    that is not the one it is on) reports the nearest one (hop 0, now); else it relays the winning report
    of `freshest_relay` one hop older; else none. The candidates are the neighbours it hears and
    (`vacancy_memory`) itself, so that a robot no neighbour reaches keeps its own last report: `own`
    (own_memory) is that report from its memory, else its broadcast as delivered. `free`: (w > 0) &
    (dist > delta_1) per live pair, if known."""
    if free is None:
        free = (w > 0) & (live.dist > p.delta_1)
    first = first_where(live.robot, free)                                   # nearest free target first
    seer = live.robot[first]                                                # the robots that see a vacancy
    at_broadcast = as_complex(state.vacancy_at)
    mine = (own.hop, own.stamp, own.at_z) if own is not None else (state.vacancy_hop, state.vacancy_stamp, at_broadcast)
    ci, cj = heard.i, heard.j
    stamped = p.vacancy_relay == "stamped"
    seen = own_seen = None
    if p.vacancy_skip_seen:
        # a report of a vacancy inside i's own range is one i sees taken (else i would see it free and report
        # it itself): no candidate, so i adopts the next freshest instead of chasing it
        limit = p.r_s ** 2
        z = as_complex(P)
        to = at_broadcast[cj] - z[ci]
        seen = to.real * to.real + to.imag * to.imag <= limit              # nan (no report): not seen
        if p.vacancy_memory:
            to_own = mine[2] - z
            own_seen = to_own.real * to_own.real + to_own.imag * to_own.imag <= limit
        if not stamped:
            keep = (~seen).nonzero()[0]
            ci, cj, seen = ci[keep], cj[keep], None
    # the candidate with the smallest broadcast vacancy hop count, ties to the lowest index ("hop"),
    # after the freshest report first ("stamped"); its key hop (n + 1) + index holds its hop count
    best, freshest = relay_keys(ci, cj, n, state.vacancy_hop, state.vacancy_stamp if stamped else None,
                                (mine[0], mine[1]) if p.vacancy_memory else None, seen, own_seen)
    relay_hop, index = np.divmod(best, n + 1)                               # no candidate: hop n + 1, not valid
    if p.vacancy_memory:
        own_wins = index == np.arange(n)                                    # i itself: its own report
        at_r = np.where(own_wins, mine[2], at_broadcast[index])            # the winner's report, x + iy
        stamp_r = freshest if stamped else np.where(own_wins, mine[1], state.vacancy_stamp[index])
    else:
        at_r = at_broadcast[index]
        stamp_r = freshest if stamped else state.vacancy_stamp[index]
    valid = (relay_hop < n) & np.isfinite(at_r.real)
    if stamped:
        valid &= stamp_r >= t_now - p.vacancy_ttl - 1e-9
    invalid = ~valid
    hop = relay_hop + 1                                                     # valid: relay_hop + 1 <= n
    np.putmask(hop, invalid, n)
    hop[seer] = 0
    at_z = at_r                                                             # (fresh arrays: written in place)
    np.putmask(at_z, invalid, complex(np.nan, np.nan))
    at_z[seer] = as_complex(Q)[live.target[first]]
    stamp = stamp_r
    np.putmask(stamp, invalid, -np.inf)
    stamp[seer] = t_now
    return VacancyReports(hop, at_z.view(float).reshape(n, 2), stamp, at_z)


def vacancy_escape(P: np.ndarray, reports: VacancyReports, stuck: np.ndarray, n: int, p: MeanShiftParams
                   ) -> np.ndarray:
    """The escape velocity: each `stuck` robot that holds a report heads for it at vacancy_speed."""
    escape = np.zeros((n, 2))
    at_z = reports.at_z
    stuck = stuck & np.isfinite(at_z.real)
    stuck = stuck.nonzero()[0]
    to_vacancy = at_z[stuck] - as_complex(P)[stuck]
    rows = (p.vacancy_speed * to_vacancy.view(float).reshape(-1, 2)
            / np.maximum(np.hypot(to_vacancy.real, to_vacancy.imag), 1e-12)[:, None])
    as_complex(escape)[stuck] = rows.view(complex).ravel()                 # (a 1-d write: cheaper)
    return escape


def yield_to_capturers(escape: np.ndarray, escaping: np.ndarray, heard: NeighbourPairs,
                       capturing_before: np.ndarray, n: int, p: MeanShiftParams) -> np.ndarray:
    """`escape_yields`: an `escaping` robot drops the part of its escape velocity that presses on a
    neighbour within r_avoid that broadcast "capturing" last cycle (it slides round it instead of
    shoving it off its target through (16)); its speed does not grow."""
    ni, nj, nd = heard.i, heard.j, heard.dist
    press = escaping[ni].nonzero()[0]                                       # the pairs of the few escaping robots
    press = press[capturing_before[nj[press]] & (nd[press] < p.r_avoid)]
    if not len(press):
        return escape
    pi, o, d = ni[press], heard.offset[press], np.maximum(nd[press], 1e-12)
    minus_d = -d
    ux, uy = o.real / minus_d, o.imag / minus_d                             # (p_j - p_i) / d_ij (-x / d, bit for bit)
    z = as_complex(escape)
    e = z[pi]
    into = np.maximum(e.real * ux + e.imag * uy, 0.0)
    rows = escaping.nonzero()[0]                                            # only these rows change (every pi is one)
    slot = np.searchsorted(rows, pi)
    mine = z[rows]
    speed = np.hypot(mine.real, mine.imag)
    mine = mine.view(float).reshape(-1, 2)
    mine = mine - columns(np.bincount(slot, weights=into * ux, minlength=len(rows)),
                          np.bincount(slot, weights=into * uy, minlength=len(rows)))
    new_speed = np.hypot(mine[:, 0], mine[:, 1])
    out = escape.copy()
    mine = mine * np.where(new_speed > speed, speed / np.maximum(new_speed, 1e-12), 1.0)[:, None]
    as_complex(out)[rows] = mine.view(complex).ravel()                     # (a 1-d write: cheaper)
    return out

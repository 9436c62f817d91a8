"""Sequence-numbered hop counts (`hop_sequence`, improved, off): a vanished blocked robot's field is dropped,
not counted up.

Eq. (7) relays h_i = min_j h_j + 1 from the blocked robots (h = 0). When a blocked robot finds a target its
neighbours keep reading each other's old values, and the field around it counts up one relay at a time (the
distance-vector "count to infinity"); under latency one relay takes L + 1 control periods, so for many cycles
settled robots shift along a gradient (8) toward a robot that is no longer blocked. As in DSDV routing, each
hop count carries a sequence number of its source:

- a blocked robot (h_i = 0) broadcasts `source_stamp` = the time now and `source_id` = itself;
- any other robot relays the freshest stamp (and its source) among the heard neighbours j that give its
  minimum h_j in (7);
- a robot whose relayed stamp has not advanced beyond the freshest it relayed from that source for more than
  `hop_sequence` of its own control cycles reads its source as gone (a live blocked robot re-stamps every
  cycle, and a relay chain passes each new stamp on, however late): it broadcasts h_i = n with no source,
  and from then on ignores hop counts that carry that source with a stamp no newer than the one it gave up
  (a source that blocks again stamps newer ones).

Everything here is a robot's own memory or a broadcast that passes through the fault layer like the hop count
itself (latency, loss, the radio), read only over the heard pairs. Clocks: the stamps are times of the
robots' clocks, assumed synchronised (as the vacancy reports' stamps are); `source_id` assumes each robot
has an identity it can put in a message (its radio address). With one-cycle-old broadcasts and no
loss a live source's stamp advances every cycle, so the rule would act only on a vanished source's field, after
`hop_sequence` cycles; it acts only where a robot hears late (`hears_late`: its freshest heard hop count is
more than 1.5 control periods old), so runs with one-cycle-old broadcasts are unchanged.
"""

from __future__ import annotations

import numpy as np

from .meanshift_tables import NeighbourPairs

#: columns of MeanShiftState.source_memory (a robot's own memory, not a broadcast)
OWN_STAMP, OWN_ID, STALL, DROPPED_STAMP, DROPPED_ID = range(5)
#: OWN_STAMP: the freshest stamp of the robot's current source (OWN_ID) it has relayed; STALL: cycles since it
#: last advanced; DROPPED_*: the source it gave up last, and that source's freshest stamp it had relayed


def sequence_init(n: int) -> dict:
    """Initial broadcasts (no source known) and memory (nothing given up)."""
    memory = np.zeros((n, 5))
    memory[:, [OWN_STAMP, DROPPED_STAMP]] = -np.inf
    memory[:, [OWN_ID, DROPPED_ID]] = -1.0
    return {"source_stamp": np.full(n, -np.inf), "source_id": np.full(n, -1, dtype=np.int64),
            "source_memory": memory}


def given_up(pairs: NeighbourPairs, source_stamp: np.ndarray, source_id: np.ndarray,
             memory: np.ndarray) -> np.ndarray:
    """Per heard pair (i, j): whether j's hop count carries the source robot i gave up, with a stamp no newer
    than the one it gave up (eq. (7) then reads h_j = n)."""
    i, j = pairs.i, pairs.j
    dropped = memory[i, DROPPED_ID]
    return (dropped >= 0) & (source_id[j] == dropped) & (source_stamp[j] <= memory[i, DROPPED_STAMP])


def relayed_source(pairs: NeighbourPairs, h_prev_j: np.ndarray, h_min: np.ndarray, source_stamp: np.ndarray,
                   source_id: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Per robot, the freshest (stamp, source) among the heard neighbours whose h_j is its minimum in (7)
    (-inf, -1: none)."""
    stamp, ident = np.full(n, -np.inf), np.full(n, -1, dtype=np.int64)
    on_min = (h_prev_j == h_min[pairs.i]).nonzero()[0]
    if len(on_min):
        i, j = pairs.i[on_min], pairs.j[on_min]
        order = np.lexsort((-source_stamp[j], i))
        first = order[np.r_[True, i[order][1:] != i[order][:-1]]]
        stamp[i[first]], ident[i[first]] = source_stamp[j[first]], source_id[j[first]]
    return stamp, ident


def hears_late(pairs: NeighbourPairs, hop_stamp: np.ndarray | None, t: float, dt: float, n: int) -> np.ndarray:
    """Per robot: whether even its freshest heard hop count broadcast is older than 1.5 control periods (by the
    time it was computed, `hop_stamp`): latency, or every neighbour's messages lost. With broadcasts one
    cycle old (the paper's lock-step case) nobody does."""
    if hop_stamp is None:
        return np.ones(n, bool)
    freshest = np.full(n, -np.inf)
    np.maximum.at(freshest, pairs.i, hop_stamp[pairs.j])
    return t - freshest > 1.5 * dt


def sequence_update(h_new: np.ndarray, has_targets: np.ndarray, pairs: NeighbourPairs, h_prev_j: np.ndarray,
                    h_min: np.ndarray, state, t: float, dt: float, n: int, stall_limit: int
                    ) -> tuple[np.ndarray, dict]:
    """This cycle's h_i (n where a source is given up) and the new stamp broadcasts and memory.

    A robot that sees no target keeps its h_i (Algorithm 1, line 2) and its stamp; a blocked robot stamps
    itself; the others relay (`relayed_source`) and count the cycles their stamp has not advanced. Only a
    robot that `hears_late` gives a source up: with fresh broadcasts a vanished source's field counts up one
    hop per cycle, as fast as any relay, and the law is left as it is."""
    memory = state.source_memory.copy()
    stamp, ident = relayed_source(pairs, h_prev_j, h_min, state.source_stamp, state.source_id, n)
    blocked = has_targets & (h_new == 0)
    stamp = np.where(blocked, t, stamp)
    ident = np.where(blocked, np.arange(n), ident)
    keep = ~has_targets                                                     # no target in view: as last cycle
    stamp = np.where(keep, memory[:, OWN_STAMP], stamp)
    ident = np.where(keep, memory[:, OWN_ID], ident).astype(np.int64)
    relaying = has_targets & ~blocked & (h_new < n)
    same = ident == memory[:, OWN_ID]
    advanced = ~same | (stamp > memory[:, OWN_STAMP])                       # a newer stamp, or another source
    best = np.where(same, np.maximum(memory[:, OWN_STAMP], stamp), stamp)   # the freshest of this source so far
    stall = np.where(keep, memory[:, STALL], np.where(relaying & ~advanced, memory[:, STALL] + 1, 0.0))
    drop = relaying & (stall > stall_limit)
    if drop.any():
        drop &= hears_late(pairs, state.hop_stamp, t, dt, n)
    if drop.any():
        memory[drop, DROPPED_STAMP] = best[drop]
        memory[drop, DROPPED_ID] = ident[drop]
        h_new = np.where(drop, n, h_new)
    none = (h_new >= n) & ~keep                                             # no source (or given up)
    stamp, ident, stall = np.where(none, -np.inf, stamp), np.where(none, -1, ident), np.where(none, 0.0, stall)
    memory[:, OWN_STAMP] = np.where(none, -np.inf, best)
    memory[:, OWN_ID], memory[:, STALL] = ident, stall
    return h_new, {"source_stamp": stamp, "source_id": ident, "source_memory": memory}


def with_given_up(aged: np.ndarray | None, pairs: NeighbourPairs, state, n: int) -> np.ndarray | None:
    """`aged` (cycles added to each heard pair's h_j in (7); None: none) with n added where the pair carries a
    source the robot gave up, so that h_j reads n there."""
    if state.source_memory is None or not len(pairs.j):
        return aged
    out = given_up(pairs, state.source_stamp, state.source_id, state.source_memory)
    if not out.any():
        return aged
    return np.where(out, n, 0 if aged is None else aged).astype(np.int64)

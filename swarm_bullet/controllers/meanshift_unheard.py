"""The mean-shift law with a radio shorter than the sensing range: sensed robots read as blocked sources.

With `Sensed.comm_range` < r_s a robot senses neighbours it never hears. `unheard_sources` reads such a
neighbour as a blocked robot, h_j = 0 in (7)-(8), when what the robot senses says it is one: it stands
off every target of Q (beyond the capture radius of its nearest target, within r_s of one) and a robot
the reader senses (or the reader itself) holds that nearest target. A hop count of 0 then starts at the
reader, as it would have if the blocked robot's own broadcast had reached it, and the shift (8) moves
the vacancy toward it.

Gated on the static target graph (`unheard_cut_hops`, `unheard_cut_paths`): every robot knows Q
(Algorithm 1) and its own radio range, so every robot computes the same graph of targets within the
radio range of each other. The rule acts only where the unheard robot's nearest target b is poorly
connected to the reader's nearest target a: fewer than `paths` walks of at most `hops` radio hops
through targets of Q lead from a to b. Where many walks exist (a thick shape), the robots on them relay
the unheard robot's own hop count soon enough. The table of well-connected target pairs is computed
once per target set and radio range (`well_connected`, memoised), so a step only looks pairs up in it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from .meanshift_tables import NeighbourPairs

_WELL_CONNECTED: dict[tuple, np.ndarray] = {}


def well_connected(Q: np.ndarray, comm_range: float, hops: int, paths: int) -> np.ndarray:
    """Sorted keys a * m + b of the target pairs joined by at least `paths` walks of 0..`hops` steps in the
    graph of targets within `comm_range` of each other (a to itself counts as one walk of 0 steps).
    Memoised on the target set and the three numbers: it is static for a stage."""
    key = (Q.tobytes(), float(comm_range), int(hops), int(paths))
    found = _WELL_CONNECTED.get(key)
    if found is not None:
        return found
    m = len(Q)
    tree = cKDTree(Q)
    pairs = tree.query_pairs(comm_range, output_type="ndarray")
    A = sp.coo_matrix((np.ones(2 * len(pairs)), (np.r_[pairs[:, 0], pairs[:, 1]], np.r_[pairs[:, 1], pairs[:, 0]])),
                      shape=(m, m)).tocsr()
    walks = sp.identity(m, format="csr")
    power = sp.identity(m, format="csr")
    for _ in range(hops):
        power = power @ A
        walks = walks + power
    walks = walks.tocoo()
    good = walks.data >= paths
    keys = np.sort(walks.row[good].astype(np.int64) * m + walks.col[good])
    if len(_WELL_CONNECTED) > 16:
        _WELL_CONNECTED.clear()
    _WELL_CONNECTED[key] = keys
    return keys


def in_sorted(keys: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """Per query, is it one of the sorted `keys`."""
    if not len(keys):
        return np.zeros(len(queries), bool)
    at = np.minimum(np.searchsorted(keys, queries), len(keys) - 1)
    return keys[at] == queries


def with_unheard_sources(heard: NeighbourPairs, nb: NeighbourPairs, P: np.ndarray, target_tree: Any,
                         comm_range: float, capture_radius: float, r_s: float, hops: int, paths: int
                         ) -> tuple[NeighbourPairs, np.ndarray | None]:
    """`unheard_sources`: the heard pairs plus every sensed, unheard pair (i, j) in which j reads as a blocked
    source (module docstring), and a per-pair mask of those (None: there are none). `hops` 0: no gate."""
    far = (nb.dist > comm_range).nonzero()[0]
    if not len(far):
        return heard, None
    n = len(P)
    d_t, k_t = target_tree.query(P)                                         # each robot's nearest target
    j = nb.j[far]
    far = far[(d_t[j] > capture_radius) & (d_t[j] <= r_s)]                  # j stands off every target
    if not len(far):
        return heard, None
    i, b = nb.i[far], k_t[nb.j[far]]
    on = (d_t <= capture_radius).nonzero()[0]
    holder = np.full(len(target_tree.data), -1, np.int64)
    order = on[np.lexsort((on, -d_t[on]))]                                  # the nearest robot on each target last
    holder[k_t[order]] = order
    h = holder[b]
    sensed_keys = np.sort(nb.i.astype(np.int64) * n + nb.j)
    held_keys = np.where(h >= 0, i * n + np.maximum(h, 0), -1)
    held = (h == i) | ((h >= 0) & in_sorted(sensed_keys, held_keys))       # i senses the robot that holds b
    far, i, b = far[held], i[held], b[held]
    if hops > 0 and len(far):
        m = len(target_tree.data)
        keys = well_connected(np.asarray(target_tree.data), comm_range, hops, paths)
        far = far[~in_sorted(keys, k_t[i].astype(np.int64) * m + b)]
    if not len(far):
        return heard, None
    pairs = NeighbourPairs(np.r_[heard.i, nb.i[far]], np.r_[heard.j, nb.j[far]], np.r_[heard.dist, nb.dist[far]],
                           np.r_[heard.offset, nb.offset[far]])
    return pairs, np.r_[np.zeros(len(heard.i), bool), np.ones(len(far), bool)]

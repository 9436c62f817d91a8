"""`unheard_sources` (meanshift_unheard.py): sensed but unheard robots read as blocked sources, gated on the
static target graph at the radio's range."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from swarm_bullet.controllers import meanshift as ms
from swarm_bullet.controllers.base import Sensed
from swarm_bullet.controllers.meanshift_tables import NeighbourPairs
from swarm_bullet.controllers.meanshift_unheard import well_connected, with_unheard_sources
from swarm_bullet.controllers.safety import neighbour_pairs


def _key(Q, a, b):
    return a * len(Q) + b


def test_well_connected_counts_walks_through_targets_in_radio_range():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])   # diagonal 0-3: two corners between
    stair = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])                # diagonal 0-2: one corner between
    assert _key(square, 0, 3) in well_connected(square, 1.2, 2, 2)
    assert _key(square, 0, 3) not in well_connected(square, 1.2, 2, 3)
    assert _key(stair, 0, 2) in well_connected(stair, 1.2, 2, 1)
    assert _key(stair, 0, 2) not in well_connected(stair, 1.2, 2, 2)
    assert _key(stair, 0, 2) not in well_connected(stair, 1.2, 1, 1)      # two hops away
    assert _key(stair, 0, 2) in well_connected(stair, 1.5, 1, 1)          # a longer radio joins them
    keys = well_connected(stair, 1.2, 2, 1)
    assert (np.diff(keys) > 0).all() and well_connected(stair, 1.2, 2, 1) is keys   # sorted, memoised


def _scene():
    """Robot 0 on target (0, 0); robot 1 on (1, 0); robot 2 holds (1, 1); robot 3 stands 0.64 m off target
    (1, 1), its nearest, beyond robot 0's 1.2 m radio (1.62 m) but within its 1.7 m sensing range."""
    Q = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    P = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [1.5, 0.6]])
    return P, Q


def _pairs(P, r_s=1.7):
    return NeighbourPairs(*neighbour_pairs(P, r_s, cKDTree(P), offsets=True))


def test_an_unheard_robot_off_target_beside_a_held_target_reads_as_a_source():
    P, Q = _scene()
    nb = _pairs(P)
    heard = ms.heard_pairs(nb, 1.2)
    tree = cKDTree(Q)
    pairs, sources = with_unheard_sources(heard, nb, P, tree, 1.2, 0.6, 1.7, 0, 1)
    added = set(zip(pairs.i[sources].tolist(), pairs.j[sources].tolist()))
    assert (0, 3) in added and all(j == 3 for _, j in added)
    assert len(pairs.i) == len(heard.i) + len(added)
    # (0, 0) and (1, 1) are joined through two corners, (1, 0) and (0, 1): the gate at 2 walks leaves the pair
    gated, none = with_unheard_sources(heard, nb, P, tree, 1.2, 0.6, 1.7, 2, 2)
    assert none is None and gated is heard
    for hops, paths in ((2, 3), (1, 1)):                                    # fewer walks than asked: a source
        assert with_unheard_sources(heard, nb, P, tree, 1.2, 0.6, 1.7, hops, paths)[1].sum() == len(added)
    # a robot on target is no source, nor one whose nearest target nobody the reader senses holds
    on_target = P.copy()
    on_target[3] = [1.5, 0.3]
    assert with_unheard_sources(heard, _pairs(on_target), on_target, tree, 1.2, 0.6, 1.7, 0, 1)[1] is None
    nobody = P[[0, 1, 3]]
    nb3 = _pairs(nobody)
    assert with_unheard_sources(ms.heard_pairs(nb3, 1.2), nb3, nobody, tree, 1.2, 0.6, 1.7, 0, 1)[1] is None


def test_a_source_read_from_sight_gives_the_reader_hop_count_one():
    P, Q = _scene()
    p = ms.MeanShiftParams(unheard_sources=True, unheard_cut_hops=0)
    state = ms.init(len(P), Q, p, np.random.default_rng(0))
    sensed = Sensed(P, Q, 0.1, 0.0, comm_range=1.2)
    nb = _pairs(P)
    heard = ms.heard_pairs(nb, 1.2)
    pairs, h_j, _, h_i = ms.hop_inputs(heard, nb, P, state, sensed, len(P), p)
    assert h_i[0] == 1 and (h_j[len(heard.i):] == 0).all()
    _, _, _, h_off = ms.hop_inputs(heard, nb, P, state, sensed, len(P), ms.MeanShiftParams())
    assert h_off[0] == len(P)                                               # off: nobody heard is blocked


def test_unheard_sources_change_nothing_when_every_sensed_robot_is_heard():
    Q = np.array([[x, y] for x in range(4) for y in range(3)], float)
    P0 = np.random.default_rng(3).uniform(-3, 6, (12, 2))
    P0 = P0[[i for i in range(12) if all(np.linalg.norm(P0[i] - P0[j]) > 0.35 for j in range(i))]]
    Q = Q[:len(P0)]
    paths = []
    for p, radio in ((ms.MeanShiftParams(unheard_sources=True, unheard_cut_hops=0), None),
                     (ms.MeanShiftParams(), None), (ms.MeanShiftParams(unheard_sources=True), 1.7)):
        P, rng = P0.copy(), np.random.default_rng(0)
        state = ms.init(len(P), Q, p, rng)
        for k in range(40):
            v, state = ms.step(Sensed(P, Q, 0.1, 0.1 * k, comm_range=radio), state, p, rng)
            P = P + 0.1 * v
        paths.append(P)
    np.testing.assert_array_equal(paths[0], paths[1])
    np.testing.assert_array_equal(paths[0], paths[2])
    assert not ms.MeanShiftParams(variant="literal", unheard_sources=True).resolved().unheard_sources

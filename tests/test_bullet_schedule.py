"""The order of the physics steps across region clients (worlds/bullet_schedule.py): every ghost sees
its robot's pose from the step before, and each client runs as many steps in a row as that allows
(that the physics does not depend on the order: tests/test_bullet_workers.py)."""

import numpy as np
import pytest

from swarm_bullet.worlds.bullet_schedule import step_schedule


def _check(order, clients, links, substeps):
    """Each client's steps once each, in order; a ghost's source took step k - 1 before step k."""
    assert sorted(order) == sorted((c, k) for c in clients for k in range(substeps))
    at = {step: t for t, step in enumerate(order)}
    for c in clients:
        assert [k for cc, k in order if cc == c] == list(range(substeps))
    for a, b, s0 in links:
        for k in range(max(s0, 1), substeps):
            assert at[(b, k - 1)] < at[(a, k)]


def test_unlinked_clients_run_their_period_in_a_row():
    order = step_schedule([3, 1, 2], [], 5)
    assert order == [(c, k) for c in (3, 1, 2) for k in range(5)]


def test_linked_clients_run_in_a_row_until_their_first_ghost_step():
    links = [(0, 1, 4), (1, 0, 4)]          # a pair across the border that could touch from step 4
    order = step_schedule([0, 1], links, 10)
    _check(order, [0, 1], links, 10)
    assert order[:4] == [(0, 0), (0, 1), (0, 2), (0, 3)]   # client 0 runs ahead until step 4
    assert order[4:9] == [(1, k) for k in range(5)]       # then client 1 catches up and leads by one


@pytest.mark.parametrize("seed", range(5))
def test_random_links_keep_every_ghost_one_step_behind_its_robot(seed):
    rng = np.random.default_rng(seed)
    clients = list(range(7))
    links = [(int(a), int(b), int(s)) for a, b, s in zip(rng.integers(0, 7, 12), rng.integers(0, 7, 12),
                                                          rng.integers(0, 10, 12)) if a != b]
    order = step_schedule(clients, links, 10)
    _check(order, clients, links, 10)
    runs = sum(1 for x, y in zip(order, order[1:]) if x[0] == y[0])
    assert runs > 0


def _check_rounds(rounds, clients, links, substeps, group):
    """As `_check`, and a ghost of another group's client sees only steps of earlier rounds."""
    _check([step for order in rounds for step in order], clients, links, substeps)
    round_of = {step: t for t, order in enumerate(rounds) for step in order}
    for a, b, s0 in links:
        for k in range(max(s0, 1), substeps):
            if group[a] != group[b]:
                assert round_of[(b, k - 1)] < round_of[(a, k)]


def test_one_group_is_one_round_of_the_step_schedule():
    from swarm_bullet.worlds.bullet_schedule import round_schedule

    links = [(0, 1, 4), (1, 0, 4), (2, 1, 7)]
    rounds = round_schedule([0, 1, 2], links, 10)
    assert rounds == [step_schedule([0, 1, 2], links, 10)]
    assert round_schedule([0, 1, 2], links, 10, {0: 0, 1: 0, 2: 0}) == rounds


def test_a_pair_across_groups_needs_a_round_per_step_from_its_first_ghost_step():
    from swarm_bullet.worlds.bullet_schedule import round_schedule

    links = [(0, 1, 4), (1, 0, 4)]
    group = {0: 0, 1: 1, 2: 1}
    rounds = round_schedule([0, 1, 2], links, 10, group)
    _check_rounds(rounds, [0, 1, 2], links, 10, group)
    assert len(rounds) == 1 + 10 - 4          # steps 0-3 (and all of client 2) in the first round
    assert rounds[0] == [(0, k) for k in range(4)] + [(1, k) for k in range(4)] + [(2, k) for k in range(10)]


@pytest.mark.parametrize("seed", range(5))
def test_random_groups_take_at_most_one_round_per_step(seed):
    from swarm_bullet.worlds.bullet_schedule import round_schedule

    rng = np.random.default_rng(seed)
    clients = list(range(8))
    group = {c: c * 3 // 8 for c in clients}
    links = [(int(a), int(b), int(s)) for a, b, s in zip(rng.integers(0, 8, 14), rng.integers(0, 8, 14),
                                                          rng.integers(0, 10, 14)) if a != b]
    rounds = round_schedule(clients, links, 10, group)
    _check_rounds(rounds, clients, links, 10, group)
    assert 1 <= len(rounds) <= 10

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

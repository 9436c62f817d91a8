"""The bullet world's region split (worlds/bullet_regions.py): several pybullet clients, robots
handed over at region borders with their state, contacts across borders seen through ghosts."""

import numpy as np
import pytest

from swarm_bullet.robots import robot_profile
from swarm_bullet.worlds.bullet import BulletWorld
from swarm_bullet.worlds.bullet_regions import RegionGrid, client_count, grid_shape

PAPER = robot_profile("paper-sim")


def test_grid_splits_robots_into_regions_of_equal_counts():
    rng = np.random.default_rng(3)
    pos = rng.normal(0.0, [5.0, 1.0], (600, 2))        # a long, uneven swarm
    grid = RegionGrid(pos, 6)
    assert (grid.columns, grid.rows) == grid_shape(6) == (2, 3)
    counts = np.bincount(grid.region(pos), minlength=grid.count)
    assert counts.min() >= 99 and counts.max() <= 101
    assert client_count(600, 0) == 1 and client_count(600, 600) == 1 and client_count(601, 100) == 8


def test_owner_changes_only_beyond_the_margin():
    grid = RegionGrid(np.array([[0.0, -1.0], [0.0, 1.0]]), 2)    # 2 rows, the border at y = 0
    assert grid.columns == 1 and grid.rows == 2
    owner = np.array([0])
    for y, expect in ((0.0, 0), (0.29, 0), (0.31, 1)):
        assert grid.owners(np.array([[5.0, y]]), owner, 0.3).tolist() == [expect]
    # back again: the robot now in region 1 stays there until 0.3 m past the border
    assert grid.owners(np.array([[0.0, -0.29]]), np.array([1]), 0.3).tolist() == [1]
    assert grid.owners(np.array([[0.0, -0.31]]), np.array([1]), 0.3).tolist() == [0]


def _head_on(robots_per_client, polling="physics"):
    """Two paper-sim robots driven head-on along y; the border between their regions is y = 0."""
    with BulletWorld(PAPER, dt=0.1, robots_per_client=robots_per_client, safety_limit=False,
                     contact_polling=polling) as w:
        w.reset(np.array([[0.0, -1.0], [0.0, 1.0]]), np.array([np.pi / 2, -np.pi / 2]))
        clients = len(set(w._owner.tolist()))
        events, trace = [], []
        for _ in range(20):
            w.step(np.array([[0.0, 1.0], [0.0, -1.0]]))
            events += [(round(c.t, 6), c.i, c.j) for c in w.contacts()]
            trace.append(w.positions)
        return clients, events, np.array(trace)


@pytest.mark.parametrize("polling", ["physics", "physics-global", "control"])
def test_head_on_pair_meeting_on_a_border_reports_its_contact(polling):
    one, events_one, trace_one = _head_on(0, polling)
    two, events_two, trace_two = _head_on(1, polling)
    assert (one, two) == (1, 2)
    assert events_one and events_two == events_one           # the same physics steps, every period
    # they stop each other: neither passes through the other's ghost
    assert trace_two[-1, 0, 1] < trace_two[-1, 1, 1] - 2 * PAPER.r_body + 0.01
    np.testing.assert_allclose(trace_two[:9], trace_one[:9], atol=1e-9)   # same until they meet


def test_handover_carries_the_robots_state():
    traces, handovers, owners = [], [], []
    for rpc in (0, 1):
        with BulletWorld(PAPER, dt=0.1, robots_per_client=rpc) as w:
            # robot 0 drives across the border between the two regions (y = 1.25) at 1 m/s
            w.reset(np.array([[0.0, -0.5], [5.0, 3.0]]), np.array([np.pi / 2, 0.0]))
            owners.append(w._owner.tolist())
            trace = []
            for _ in range(30):
                w.step(np.array([[0.0, 1.0], [0.0, 0.0]]))
                v, omega = w.body_velocities()
                trace.append([*w.positions[0], w.headings[0], v[0], omega[0]])
            traces.append(np.array(trace))
            handovers.append(w._handovers)
            owners[-1].append(w._owner.tolist())
    assert handovers == [0, 1] and owners[1] == [0, 1, [1, 1]]
    assert traces[0][-1, 1] > 1.25 + 0.3 + 0.5              # it went well past border and margin
    np.testing.assert_allclose(traces[1], traces[0], atol=1e-6)   # pose, speed, yaw rate


def _assert_ghosts_parked_or_on_their_robots(w):
    """A ghost stands where its robot was at the last physics step, or is parked far away."""
    import pybullet as p

    from swarm_bullet.worlds.bullet_regions import PARK

    for pool in w._ghosts:
        for ghost in pool.free:
            assert p.getBasePositionAndOrientation(ghost, physicsClientId=pool.cid)[0][0] == PARK
        for robot, ghost in pool.of.items():
            at = np.array(p.getBasePositionAndOrientation(ghost, physicsClientId=pool.cid)[0])
            assert at[0] == PARK or np.linalg.norm(at[:2] - w._com_pos[robot][:2]) < 0.05


def test_split_world_is_deterministic_and_keeps_a_crowd_apart():
    rng = np.random.default_rng(5)
    pos = np.stack(np.divmod(np.arange(24), 6), axis=1) * 0.45
    runs = []
    for _ in range(2):
        with BulletWorld(PAPER, dt=0.1, robots_per_client=6) as w:
            w.reset(pos, rng.uniform(-np.pi, np.pi, 24) * 0 + 0.3)
            assert len(w._cids) == 4
            cmd = np.random.default_rng(1)
            events = []
            for _ in range(15):
                w.step(cmd.normal(0.0, 1.0, (24, 2)))
                events += [(c.t, c.i, c.j) for c in w.contacts()]
            runs.append((w.positions, events, w._handovers))
            _assert_ghosts_parked_or_on_their_robots(w)
    assert np.array_equal(runs[0][0], runs[1][0]) and runs[0][1:] == runs[1][1:]
    assert runs[0][1] == []                                  # U5 keeps them apart across borders too


def test_ghost_pool_parks_what_is_not_needed_yet_or_any_more():
    import pybullet as p

    from swarm_bullet.worlds.bullet_regions import PARK, GhostPool

    cid = p.connect(p.DIRECT)
    try:
        pool = GhostPool(cid, p.createCollisionShape(p.GEOM_SPHERE, radius=0.1, physicsClientId=cid))

        def where(ghost):
            return p.getBasePositionAndOrientation(ghost, physicsClientId=cid)[0][0]

        for first in (0, 3):
            [(start, robot, ghost)] = pool.plan({7: first})
            assert (start, robot) == (first, 7) and pool.robot[ghost] == 7
            p.resetBasePositionAndOrientation(ghost, (1.0, 1.0, 0.0), (0, 0, 0, 1), physicsClientId=cid)
            assert pool.plan({7: 4})[0][2] == ghost and where(ghost) == PARK   # not needed before step 4
            p.resetBasePositionAndOrientation(ghost, (1.0, 1.0, 0.0), (0, 0, 0, 1), physicsClientId=cid)
            assert pool.plan({}) == [] and where(ghost) == PARK and pool.free == [ghost]
    finally:
        p.disconnect(cid)


def test_overfull_client_redraws_the_borders_and_reset_starts_afresh():
    with BulletWorld(PAPER, dt=0.1, robots_per_client=3) as w:
        # 12 robots in four 3-robot regions; then all drive to the -x, -y corner
        pos = np.stack(np.divmod(np.arange(12), 4), axis=1) * 1.2 + 0.01 * np.arange(12)[:, None]
        w.reset(pos, np.full(12, -3 * np.pi / 4))
        assert len(w._cids) == 4 and sorted(len(m) for m in w._members) == [3, 3, 3, 3]
        for _ in range(25):
            w.step(np.tile([-0.7, -0.7], (12, 1)))
            assert max(len(m) for m in w._members) <= 2 * 3 + 12 // 2   # redrawn before it grows on
        assert w._rebalances >= 1 and w._handovers > 0
        assert w.contacts() == [] and np.all(np.isfinite(w.positions))
        w.reset(np.array([[0.0, 0.0], [1.0, 0.0]]), np.zeros(2))    # fewer robots: one client
        assert len(w._cids) == 1 and w._ghosts == [] and w.n == 2
        w.step(np.array([[0.3, 0.0], [0.3, 0.0]]))
        assert np.all(w.positions[:, 0] > [0.0, 1.0])

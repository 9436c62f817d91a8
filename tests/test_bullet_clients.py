"""The bullet world's DIRECT clients: a closed world's clients serve the next world
(bullet_engine.open_direct / release_direct) with the physics of a new client, bit for bit."""

import numpy as np
import pybullet as p
import pytest

from swarm_bullet.robots import ROBOT_PROFILES
from swarm_bullet.worlds import bullet_engine
from swarm_bullet.worlds.bullet import BulletWorld
from swarm_bullet.worlds.bullet_engine import close_idle_clients


def crowd_run(prepare=None, n: int = 12, periods: int = 12):
    """A crowd of paper-sim robots driven into each other (contacts on): its client, final poses
    and velocities, tilts, and contact events."""
    rng = np.random.default_rng(3)
    side = int(np.ceil(np.sqrt(n)))
    pos = np.stack(np.divmod(np.arange(n), side), axis=1) * 0.4
    with BulletWorld(ROBOT_PROFILES["paper-sim"], safety_limit=False) as w:
        if prepare is not None:
            prepare(w)
        w.reset(pos, rng.uniform(-np.pi, np.pi, n))
        events = []
        for _ in range(periods):
            w.step(rng.uniform(-2.0, 2.0, (n, 2)))
            events += [(c.t, c.i, c.j) for c in w.contacts()]
        v, om = w.body_velocities()
        return w.client, np.column_stack([w.positions, w.headings, v, om, w.tilts()]), events


def test_a_reused_client_gives_the_physics_of_a_new_one_bit_for_bit():
    close_idle_clients()
    fresh_cid, fresh, fresh_events = crowd_run()             # a new client: no resetSimulation
    reused_cid, reused, reused_events = crowd_run()          # the client the first world left
    assert reused_cid == fresh_cid
    # a new client that the world resets before use all the same (resetSimulation on an empty client)
    close_idle_clients()
    _, again, again_events = crowd_run(prepare=lambda w: w._empty.clear())
    assert len(fresh_events) > 5                              # the crowd does touch
    for other, events in ((reused, reused_events), (again, again_events)):
        np.testing.assert_array_equal(other, fresh)
        assert events == fresh_events


def test_an_idle_client_someone_else_uses_is_left_to_them():
    close_idle_clients()
    with BulletWorld(ROBOT_PROFILES["paper-sim"]) as w:
        w.reset(np.zeros((1, 2)), np.zeros(1))
        cid = w.client
    assert p.isConnected(physicsClientId=cid) and p.getNumBodies(physicsClientId=cid) == 0
    # code that calls pybullet without a client id talks to client 0, perhaps this idle one
    theirs = p.createMultiBody(1.0, p.createCollisionShape(p.GEOM_SPHERE, radius=0.1, physicsClientId=cid),
                               physicsClientId=cid)
    with BulletWorld(ROBOT_PROFILES["paper-sim"]) as w:
        w.reset(np.zeros((1, 2)), np.zeros(1))
        assert w.client != cid
    assert p.getNumBodies(physicsClientId=cid) == 1 and p.getBodyUniqueId(0, physicsClientId=cid) == theirs
    p.disconnect(physicsClientId=cid)
    close_idle_clients()


@pytest.mark.parametrize("worlds", [1, bullet_engine.IDLE_CLIENTS + 2])
def test_closed_worlds_keep_at_most_idle_clients(worlds):
    close_idle_clients()
    made = [BulletWorld(ROBOT_PROFILES["paper-sim"]) for _ in range(worlds)]
    cids = [w.client for w in made]
    for w in made:
        w.reset(np.zeros((1, 2)), np.zeros(1))
        w.close()
    kept = [c for c in cids if p.isConnected(physicsClientId=c)]
    assert len(kept) == min(worlds, bullet_engine.IDLE_CLIENTS)
    assert all(p.getNumBodies(physicsClientId=c) == 0 for c in kept)
    close_idle_clients()
    assert not any(p.isConnected(physicsClientId=c) for c in cids)

"""What parts of the bullet world cost, for physics_speed.py (``--loading``, ``--step-order``): making a
world and loading its robots, and stepping independent clients in one order or another.

    from bullet_costs import grid, loading, step_order     # benchmarks/ on sys.path
"""

from __future__ import annotations

import time

import numpy as np

from swarm_bullet.robots import robot_profile
from swarm_bullet.worlds.bullet import BulletWorld


def grid(n: int, spacing: float = 0.6) -> np.ndarray:
    side = int(np.ceil(np.sqrt(n)))
    ij = np.stack(np.divmod(np.arange(n), side), axis=1).astype(float)
    return (ij - (side - 1) / 2) * spacing


def loading(ns, profile: str, options: dict, repeat: int) -> list[dict]:
    """CPU ms per robot to make a world and load n robots (``BulletWorld(...)`` + ``reset``): "fresh"
    with the idle clients earlier worlds left (as any world after the first in a process), "new"
    with new clients only (as the first world of a process); "again": a second ``reset`` of the same
    world; "close": ``close()``. The median of ``repeat`` runs each."""
    from swarm_bullet.worlds.bullet_engine import close_idle_clients

    prof = robot_profile(profile)
    rows = []
    print(f"{'n':>5} {'fresh ms/robot':>15} {'new clients':>12} {'again ms/robot':>15} {'close':>7} {'clients':>8}")
    for n in ns:
        times: dict[str, list[float]] = {"fresh": [], "new": [], "again": [], "close": []}
        pos, head = grid(n, 0.9), np.zeros(n)
        for _ in range(max(1, repeat)):
            for kind in ("new", "fresh"):
                if kind == "new":
                    close_idle_clients()
                c0 = time.process_time()
                world = BulletWorld(prof, dt=0.1, **options)
                try:
                    world.reset(pos, head)
                    c1 = time.process_time()
                    times[kind].append(1e3 * (c1 - c0) / n)
                    if kind == "fresh":
                        world.reset(pos, head)
                        times["again"].append(1e3 * (time.process_time() - c1) / n)
                    clients = len(world._cids)
                finally:
                    c2 = time.process_time()
                    world.close()
                    if kind == "fresh":
                        times["close"].append(1e3 * (time.process_time() - c2) / n)
        med = {k: float(np.median(v)) for k, v in times.items()}
        row = {"n": n, "fresh_ms_per_robot": med["fresh"], "new_clients_ms_per_robot": med["new"],
               "again_ms_per_robot": med["again"], "close_ms_per_robot": med["close"], "clients": clients}
        print(f"{n:>5} {med['fresh']:>15.3f} {med['new']:>12.3f} {med['again']:>15.3f} {med['close']:>7.3f} "
              f"{clients:>8}", flush=True)
        rows.append(row)
    return rows


def step_order(clients: int, robots: int, repeat: int, profile: str = "paper-sim") -> dict:
    """CPU us per robot and physics step of ``clients`` independent one-client worlds of ``robots``
    robots each (random wheel speeds, 0.9 m grid), stepped for one control period either client by
    client ("rows": each client's 10 steps in a row) or round-robin (step k of every client, then
    step k + 1): the same physics, in a different order. Median over ``repeat`` alternated rounds."""
    from swarm_bullet.worlds.bullet_engine import p

    prof = robot_profile(profile)
    rng = np.random.default_rng(0)
    worlds = [BulletWorld(prof, dt=0.1) for _ in range(clients)]
    res: dict = {"rows": [], "round-robin": []}
    try:
        for w in worlds:
            w.reset(grid(robots, 0.9), rng.uniform(-np.pi, np.pi, robots))
        for _ in range(max(1, repeat) + 1):                  # the first round warms up
            for mode in res:
                for w in worlds:
                    wl = rng.uniform(-1.0, 1.0, robots) * prof.v_max / prof.wheel_radius
                    w._send_wheel_targets(wl, wl * rng.uniform(0.5, 1.0, robots))
                c0 = time.process_time()
                order = [(w, k) for w in worlds for k in range(w.substeps)] if mode == "rows" else \
                    [(w, k) for k in range(worlds[0].substeps) for w in worlds]
                for w, _ in order:
                    p.stepSimulation(physicsClientId=w.client)
                res[mode].append(1e6 * (time.process_time() - c0) / len(order) / robots)
    finally:
        for w in worlds:
            w.close()
    out = {mode: float(np.median(v[1:])) for mode, v in res.items()}
    print(f"{clients} clients of {robots} robots: us per robot and physics step, rows {out['rows']:.2f}, "
          f"round-robin {out['round-robin']:.2f} (x{out['round-robin'] / out['rows']:.2f})")
    return {"clients": clients, "robots": robots, **out}

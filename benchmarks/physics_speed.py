"""Real-time factor of the bullet world (simulated s per wall s), wheels and contact sensing on.

    python benchmarks/physics_speed.py            # n = 10, 50, 200, 350 + tracking errors
    python benchmarks/physics_speed.py --quick    # shorter runs
    python benchmarks/physics_speed.py --n 200 --profile paper-sim --polling control
    python benchmarks/physics_speed.py --repeat 5 --baseline /tmp/old   # A/B against another checkout
    python benchmarks/physics_speed.py --formation --n 10 350 1000 --baseline /tmp/old --no-tracking
    python benchmarks/physics_speed.py --formation --n 10 --repeat 8 --baseline /tmp/old --split
    python benchmarks/physics_speed.py --loading --n 10 100 1000 --repeat 3 --profile paper-sim
    python benchmarks/physics_speed.py --step-order 12 84 --repeat 5
    python benchmarks/physics_speed.py --at-rest --n 200 350 --shapes star dna --timeouts 1 120

RTF = simulated seconds per wall-clock second (the "RTF cpu" column divides by this process's CPU
time instead, which is steadier on a shared machine). Robots start on a square grid 0.6 m apart and follow random-ish planar commands (a slowly
turning direction per robot, speed up to v_max, new command every control period of 0.1 s), so
neighbours do bump into each other. Loading time is reported separately and not counted in the
real-time factor. The last line is one JSON object with all numbers.

``--baseline DIR`` loads the bullet world of another checkout (``DIR/swarm_bullet``, e.g. made with
``git archive COMMIT | tar -x -C DIR``) beside this one and runs the two alternately, each run
starting from the same state, so that both see the same machine load; it prints the ratio of the
two real-time factors (this / baseline; median and per pair of runs). On a shared machine the
single RTF figures swing by +-30%, the ratio much less.

``--formation`` times a real formation run instead: `swarm_bullet.runner.run_scenario` on the
Fig. 5 star scenario (paper-sim robot, start "around") in the bullet world with a stage timeout of
T2 simulated seconds (``--timeouts T1 T2``). The clock is read after every world step: cost = CPU
s of this process from the first step at or after T1 to the last step, over the simulated time
between them, so loading, the first steps and the run's final metrics are left out; RTF =
1 / cost. With ``--baseline`` both trees run the same scenario alternately. ``--split`` also
prints each tree's CPU ms per control period in ``stepSimulation``, in the rest of the world's
step and outside it (the controller and the runner). ``--versus KEY=VALUE``
(repeatable) instead compares this tree's options with and without those keys, alternately, by
wall-clock time, and checks that both give the same run (final M1, contacts, min pair distance):

    python benchmarks/physics_speed.py --formation --n 350 1000 --repeat 2 --set robots_per_client=100 --versus workers=2

``--at-rest`` measures how much robot-time of formation runs (``--shapes``, ``--n``, to M2 or T2)
could sleep: the fraction of robot control periods whose wheel rim speeds sent and read back are
both below 1, 3 and 10 mm/s, and among the robots within 2 cm of a target; then the cost of 50
robots at rest, awake and put to sleep by Bullet's activation states (docs/physics.md, "Sleeping
robots at rest").

``--rest-levers`` runs formation runs to M2 (``--shapes``, ``--n``, ``--seeds`` from ``--seed-from``) with
the law as is (a), with ``[params] hold_radius = 0.02`` (b) and with that and ``[bullet]
sleep_at_rest`` (c), alternated (``--runs``: which of them): CPU s per simulated s and to M2, M2,
contacts, smallest pair distance, robot-time asleep. ``--params KEY=VALUE`` sets a [params] key of
this tree's ``--formation`` runs:

    python benchmarks/physics_speed.py --rest-levers --n 200 350 --shapes star dna --seeds 3 --timeouts 1 120
    python benchmarks/physics_speed.py --formation --n 350 --timeouts 1 120 --baseline /tmp/old --params hold_radius=0.02 --set sleep_at_rest=true

``--physics-hz`` and ``--iterations`` set the physics rate and the solver iterations per physics
step: of both trees' worlds in the random-command runs, of this tree's world only (as ``--set``)
with ``--formation``, ``--loading`` and ``--step-order``:

    python benchmarks/physics_speed.py --formation --n 10 350 --physics-hz 50 --iterations 20 --baseline /tmp/old

``--clock wall`` compares the trees by wall-clock seconds per simulated second instead of this
process's CPU seconds: the measure for ``--set workers=K``, whose worker processes' CPU time is not
this process's (on a machine with K free cores; another job on it slows the wall clock):

    python benchmarks/physics_speed.py --formation --n 350 --timeouts 1 120 --baseline /tmp/old --clock wall --set workers=2
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
import time
from contextlib import contextmanager
from itertools import product
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bullet_costs import grid, loading, step_order
from checkout import load_checkout
from pool import key_values

from swarm_bullet.robots import robot_profile
from swarm_bullet.worlds.bullet import BulletSettings, BulletWorld


def load_baseline(path: str):
    """The bullet-world module and robot_profile of the checkout at ``path`` (its swarm_bullet/)."""
    pkg = load_checkout(path, need="worlds/bullet.py")
    return importlib.import_module(pkg.__name__ + ".worlds.bullet"), importlib.import_module(pkg.__name__ + ".robots")


def run_speed(n: int, sim_seconds: float, profile: str, settings: BulletSettings,
              physics_hz: float, seed: int = 0, impl=None) -> dict:
    """One timed run; ``impl`` = (bullet module, robots module) of a baseline, or None for this tree."""
    world_cls, profile_fn = (BulletWorld, robot_profile) if impl is None else \
        (impl[0].BulletWorld, impl[1].robot_profile)
    if impl is not None:
        settings = impl[0].BulletSettings(**{k: getattr(settings, k) for k in (
            "contact_polling", "merge_fixed_links", "solver_iterations")})
    prof = profile_fn(profile)
    rng = np.random.default_rng(seed)
    world = world_cls(prof, dt=0.1, physics_hz=physics_hz, settings=settings)
    try:
        t0 = time.perf_counter()
        world.reset(grid(n), rng.uniform(-np.pi, np.pi, n))
        load_s = time.perf_counter() - t0
        direction = rng.uniform(-np.pi, np.pi, n)
        speed = rng.uniform(0.3, 1.0, n) * prof.v_max
        steps = max(1, round(sim_seconds / world.dt))
        contact_events = 0

        def command():
            nonlocal direction
            direction = direction + rng.normal(0.0, 0.3, n)
            return speed[:, None] * np.stack([np.cos(direction), np.sin(direction)], axis=1)

        # The first step (robots settle on the ground, Bullet builds its contact caches) costs
        # several ordinary steps at large n; it is timed separately.
        t0 = time.perf_counter()
        world.step(command())
        first_s = time.perf_counter() - t0
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(steps):
            world.step(command())
            contact_events += len(world.contacts())
        wall = time.perf_counter() - t0
        cpu = time.process_time() - c0
        tilt = float(np.degrees(world.tilts().max()))
        finite = bool(np.all(np.isfinite(world.positions)))
    finally:
        world.close()
    return {"n": n, "sim_s": steps * 0.1, "wall_s": wall, "rtf": steps * 0.1 / wall,
            "cpu_s": cpu, "rtf_cpu": steps * 0.1 / cpu, "first_step_s": first_s, "load_s": load_s, "contact_events": contact_events, "max_tilt_deg": tilt,
            "finite": finite}


def _scenario_api(impl_pkg):
    """(load_scenario, run_scenario, repository root) of this tree or of a baseline package."""
    if impl_pkg is None:
        from swarm_bullet import runner, scenario
        return scenario.load_scenario, runner.run_scenario, Path(__file__).resolve().parents[1]
    scenario = importlib.import_module(impl_pkg.__name__ + ".scenario")
    runner = importlib.import_module(impl_pkg.__name__ + ".runner")
    return scenario.load_scenario, runner.run_scenario, Path(impl_pkg.__file__).resolve().parents[1]


@contextmanager
def step_clock(world_cls, mark: float, split: bool = False):
    """Record (simulated time, CPU s) after the first world step at or after `mark` and after the
    last one, while the block runs (wraps ``world_cls.step``). With `split`, also the CPU s spent
    in the world's steps and in pybullet's ``stepSimulation`` (keys "step", "physics"), summed
    from the steps after the first one at `mark` (wraps both)."""
    import pybullet

    orig, orig_sim = world_cls.step, pybullet.stepSimulation
    rec: dict = {"step": 0.0, "physics": 0.0}
    inside = {"physics": 0.0}

    def timed_sim(*args, **kwargs):
        c0 = time.process_time()
        out = orig_sim(*args, **kwargs)
        inside["physics"] += time.process_time() - c0
        return out

    def step(self, velocities):
        c_in, p_in = time.process_time(), inside["physics"]
        orig(self, velocities)
        t, c, w = self.time, time.process_time(), time.perf_counter()
        rec["world"] = self
        if "t0" in rec:
            rec["step"] += c - c_in
            rec["physics"] += inside["physics"] - p_in
        elif t >= mark - 1e-9:
            rec["t0"], rec["c0"], rec["w0"] = t, c, w
        rec["t1"], rec["c1"], rec["w1"] = t, c, w

    world_cls.step = step
    if split:
        pybullet.stepSimulation = timed_sim
    try:
        yield rec
    finally:
        world_cls.step = orig
        pybullet.stepSimulation = orig_sim


def formation_scenario(n: int, timeout: float, impl_pkg=None, shape: str = "star", seed: int = 0,
                       options: dict | None = None, params: dict | None = None):
    """(scenario, run_scenario, BulletWorld class) of the Fig. 5 star scenario (paper-sim, start
    "around") in the bullet world with `shape`, `n` and one stage of `timeout` s, of this tree or of
    a baseline package."""
    from dataclasses import replace

    load, run, root = _scenario_api(impl_pkg)
    world_cls = importlib.import_module(
        ("swarm_bullet" if impl_pkg is None else impl_pkg.__name__) + ".worlds.bullet").BulletWorld
    sc = load(root / "scenarios" / "fig5_star.toml", seed=seed)
    stage = replace(sc.stages[0], shape=shape, timeout=timeout)
    sc = replace(sc, world="bullet", n=n, stages=(stage,), record_every=1e9,
                 bullet=dict(options or {}), name=f"speed-{shape}-{n}", params={**sc.params, **(params or {})})
    return sc, run, world_cls


def formation_run(n: int, timeout: float, impl_pkg=None, shape: str = "star", seed: int = 0,
                  options: dict | None = None, mark: float = 0.0, split: bool = False,
                  params: dict | None = None) -> dict:
    """One formation run through run_scenario in the bullet world: wall time, simulated time,
    contacts, the CPU cost per simulated second of the steps from `mark` on (and their CPU s), and
    the fraction of robot control periods asleep (``sleep_at_rest``)."""
    sc, run, world_cls = formation_scenario(n, timeout, impl_pkg, shape, seed, options, params)
    t0, c0 = time.perf_counter(), time.process_time()
    with step_clock(world_cls, mark, split) as clock:
        summary, _ = run(sc, progress=False)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    st = summary["stages"][0]
    span = clock.get("t1", 0.0) - clock.get("t0", 0.0)
    cost = (clock["c1"] - clock["c0"]) / span if span > 0 else float("nan")
    wall_cost = (clock["w1"] - clock["w0"]) / span if span > 0 else float("nan")
    world = clock.get("world")
    sleep = getattr(world, "_sleep", None)
    out = {"wall_s": wall, "cpu_s": cpu, "sim_s": st["sim_time_s"], "contacts": st["robot_contacts"],
           "m2_s": st["convergence_time_s"], "cpu_from_mark_s": clock.get("c1", 0.0) - clock.get("c0", 0.0),
           "asleep": sleep.slept / (n * world._steps / world.substeps) if sleep is not None and world._steps else 0.0,
           "converged": st["converged"], "cost": cost, "wall_cost": wall_cost, "span_s": span,
           "final_m1": st["final_m1"], "min_pair_distance": st["min_pair_distance_m"]}
    if split and span > 0:      # CPU s per simulated s: stepSimulation, the rest of world.step, the rest
        out["split"] = {"physics": clock["physics"] / span, "world": (clock["step"] - clock["physics"]) / span,
                        "outside": cost - clock["step"] / span}
    return out


@contextmanager
def rim_speeds(world_cls):
    """Record, after every world step, each robot's position, the wheel rim speed sent and the one
    read back (both max(|v|, |omega| b / 2), b the wheel separation) while the block runs."""
    orig, rec = world_cls.step, {"pos": [], "sent": [], "read": []}

    def step(self, velocities):
        rec["pos"].append(self.positions)
        orig(self, velocities)
        half = 0.5 * self.profile.wheel_separation
        (v, omega), (vb, omega_b) = self.last_commands, self.body_velocities()
        rec["sent"].append(np.maximum(np.abs(v), np.abs(omega) * half))
        rec["read"].append(np.maximum(np.abs(vb), np.abs(omega_b) * half))

    world_cls.step = step
    try:
        yield rec
    finally:
        world_cls.step = orig


def _percents(fractions: dict) -> str:
    return " / ".join("-" if v is None else f"{100 * v:.1f}%" for v in fractions.values())


def at_rest(ns, shapes, timeout: float, options: dict, seeds: int = 1, below=(0.001, 0.003, 0.01),
            near: float = 0.02) -> list[dict]:
    """How much of a formation run's robot-time before M2 could sleep (seeds 0 .. `seeds` - 1 of each
    shape and n): the fraction of robot control periods
    whose wheel rim speeds sent and read back (`rim_speeds`) are both below each of `below` (m/s),
    over the whole run and its second half, and among the robots within `near` of a target; the
    median rim speed sent to those."""
    from scipy.spatial import cKDTree

    rows = []
    print(f"robot-time at rest (rim speeds sent and read back both below {', '.join(f'{1e3 * b:g}' for b in below)} mm/s)")
    for shape, n, seed in product(shapes, ns, range(max(1, seeds))):
        sc, run, world_cls = formation_scenario(n, timeout, shape=shape, seed=seed, options=options)
        with rim_speeds(world_cls) as rec:
            summary, recording = run(sc, progress=False)
        st = summary["stages"][0]
        keep = len(rec["sent"]) - (1 if st["converged"] else 0)    # not the stop command held after M2
        dist = cKDTree(recording.targets[0]).query(np.array(rec["pos"][:keep]))[0]
        sent, read = np.array(rec["sent"][:keep]), np.array(rec["read"][:keep])
        late = np.arange(len(sent)) >= len(sent) // 2
        on = dist < near
        rest = {b: (sent < b) & (read < b) for b in below}
        row = {"shape": shape, "n": n, "seed": seed, "m2_s": st["convergence_time_s"], "contacts": st["robot_contacts"],
               "near_fraction": float(on.mean()), "near_fraction_second_half": float(on[late].mean()),
               "near_median_sent_m_s": float(np.median(sent[on])) if on.any() else None,
               "rest_fraction": {f"{b:g}": float(r.mean()) for b, r in rest.items()},
               "rest_fraction_second_half": {f"{b:g}": float(r[late].mean()) for b, r in rest.items()},
               "rest_fraction_near": {f"{b:g}": float(r[on].mean()) if on.any() else None for b, r in rest.items()}}
        print(f"{shape} n = {n} seed {seed}: M2 {row['m2_s']} s, {row['contacts']} contacts; at rest: whole run "
              f"{_percents(row['rest_fraction'])}, second half {_percents(row['rest_fraction_second_half'])}; within "
              f"{100 * near:g} cm of a target {100 * row['near_fraction']:.0f}% of robot-time "
              f"({100 * row['near_fraction_second_half']:.0f}% in the second half), of which at rest "
              f"{_percents(row['rest_fraction_near'])}, median rim speed sent {row['near_median_sent_m_s'] or 0:.3f} m/s",
              flush=True)
        rows.append(row)
    return rows


def sleep_cost(n: int, periods: int, repeat: int, profile: str = "paper-sim") -> dict:
    """CPU us per robot and physics step of n robots at rest (wheel targets 0, 1 m apart) awake, and
    put to sleep by Bullet's activation states (`changeDynamics(activationState=...)`), alternated
    ``repeat`` times in one world; and how far the robots moved in each state (mm per period)."""
    from swarm_bullet.worlds.bullet_engine import p

    asleep = p.ACTIVATION_STATE_ENABLE_SLEEPING | p.ACTIVATION_STATE_SLEEP
    awake = p.ACTIVATION_STATE_WAKE_UP | p.ACTIVATION_STATE_DISABLE_SLEEPING
    world = BulletWorld(robot_profile(profile), dt=0.1, robots_per_client=0)
    res: dict = {"awake": [], "asleep": [], "awake_moved_mm": [], "asleep_moved_mm": []}
    try:
        world.reset(grid(n, 1.0), np.zeros(n))
        zero = np.zeros(n)
        for _ in range(10):                      # settle: a robot still moving wakes at once
            world.step_wheels(zero, zero)
        for _ in range(max(1, repeat)):
            for mode, state in (("awake", awake), ("asleep", asleep)):
                for b in world._body_list:
                    p.changeDynamics(b, -1, activationState=state, physicsClientId=world.client)
                x0, c0 = world.positions, time.process_time()
                for _ in range(periods):
                    world.step_wheels(zero, zero)
                res[mode].append(1e6 * (time.process_time() - c0) / (periods * world.substeps * n))
                res[mode + "_moved_mm"].append(1e3 * float(np.abs(world.positions - x0).max()) / periods)
    finally:
        world.close()
    out = {k: float(np.median(v)) for k, v in res.items()}
    print(f"{n} robots at rest: us per robot and physics step awake {out['awake']:.2f}, asleep {out['asleep']:.2f} "
          f"(x{out['awake'] / out['asleep']:.1f}); largest move per period {out['awake_moved_mm']:.4f} mm awake, "
          f"{out['asleep_moved_mm']:.4f} mm asleep")
    return {"n": n, **out}


REST_LEVERS = {"a: as is": ({}, {}), "b: hold 0.02": ({"hold_radius": 0.02}, {}),
               "c: hold 0.02 + sleep": ({"hold_radius": 0.02}, {"sleep_at_rest": True})}


def rest_levers(ns, shapes, seeds, timeouts, options: dict, runs: str = "abc") -> list[dict]:
    """Formation runs to M2 (or T2) with the law as is (a), with ``hold_radius = 0.02`` (b), and with
    it and ``sleep_at_rest`` (c) (those of ``runs``), alternated per shape, n and seed: CPU s per simulated s
    from T1 on, CPU s from T1 to the end (M2), M2, contacts, min pair distance, robot-time asleep."""
    t1, t2 = timeouts
    rows = []
    print(f"formation runs (paper-sim, start around) to M2 or {t2:g} s; CPU timed from {t1:g} s")
    print(f"{'run':>22} {'cpu/sim s':>9} {'cpu to M2':>9} {'M2 s':>7} {'contacts':>8} {'min dist':>8} {'asleep':>7}")
    for shape, n, seed in product(shapes, ns, seeds):
        for label, (params, extra) in ((k, v) for k, v in REST_LEVERS.items() if k[0] in runs):
            r = formation_run(n, t2, shape=shape, seed=seed, options={**options, **extra}, mark=t1, params=params)
            row = {"shape": shape, "n": n, "seed": seed, "run": label, "cost": r["cost"], "cpu_to_end_s": r["cpu_from_mark_s"],
                   "m2_s": r["m2_s"], "contacts": r["contacts"], "min_pair_distance": r["min_pair_distance"],
                   "asleep": r["asleep"]}
            m2 = "-" if r["m2_s"] is None else f"{r['m2_s']:.1f}"
            print(f"{shape:>5} {n:>4} {seed:>2} {label:>8} {r['cost']:>9.3f} {r['cpu_from_mark_s']:>9.2f} {m2:>7} "
                  f"{r['contacts']:>8} {r['min_pair_distance']:>8.3f} {100 * r['asleep']:>6.1f}%", flush=True)
            rows.append(row)
    return rows


def versus_speed(ns, timeouts, repeat, options, versus, params=None) -> list[dict]:
    """Wall-clock cost per simulated second of formation runs with ``options`` (A) and with
    ``options`` + ``versus`` (B), alternately in this process (e.g. versus = {"workers": 2}: the
    workers' CPU time is not this process's, so the comparison is by wall clock)."""
    t1, t2 = timeouts
    both = {**options, **versus}
    print(f"formation runs (star, paper-sim, start around), stage timeout {t2:g} s, timed from {t1:g} s")
    print(f"A = {options or 'defaults'}, B = {both}; wall s per simulated s; speed-up = A / B")
    print(f"{'n':>5} {'A wall':>8} {'B wall':>8} {'A cpu':>8} {'B cpu':>8} {'speed-up':>9} {'same run':>8}")
    formation_run(ns[0], t1, options=both)                  # warm-up: imports, shape files
    rows = []
    for n in ns:
        a, b = [], []
        for _ in range(max(1, repeat)):
            a.append(formation_run(n, t2, options=options, mark=t1, params=params))
            b.append(formation_run(n, t2, options=both, mark=t1, params=params))
        ratios = [x["wall_cost"] / y["wall_cost"] for x, y in zip(a, b)]
        same = all(x["final_m1"] == y["final_m1"] and x["contacts"] == y["contacts"]
                   and x["min_pair_distance"] == y["min_pair_distance"] for x, y in zip(a, b))
        row = {"n": n, "a_wall": [x["wall_cost"] for x in a], "b_wall": [y["wall_cost"] for y in b],
               "a_cpu": [x["cost"] for x in a], "b_cpu": [y["cost"] for y in b],
               "speedups": ratios, "speedup_median": float(np.median(ratios)), "same_results": same,
               "contacts": [x["contacts"] for x in a]}
        med = {k: float(np.median(row[k])) for k in ("a_wall", "b_wall", "a_cpu", "b_cpu")}
        print(f"{n:>5} {med['a_wall']:>8.3f} {med['b_wall']:>8.3f} {med['a_cpu']:>8.3f} {med['b_cpu']:>8.3f} "
              f"{'x%.2f' % row['speedup_median']:>9} {str(same):>8}", flush=True)
        rows.append(row)
    return rows


def formation_speed(ns, timeouts, repeat, base_pkg, options, split: bool = False, params=None,
                    clock: str = "cpu") -> list[dict]:
    """Cost per simulated second of a formation run, from the steps between the two timeouts; with
    `split`, each tree's CPU ms per control period in stepSimulation, the rest of the world's step,
    and outside it (the controller, the runner), medians. ``clock = "wall"`` measures the cost in
    wall-clock seconds instead (worker processes' CPU time is not this process's: ``workers``)."""
    t1, t2 = timeouts
    key = "wall_cost" if clock == "wall" else "cost"
    rows = []
    print(f"formation runs (star, paper-sim, start around), stage timeout {t2:g} s, timed from {t1:g} s")
    print("cost = wall-clock s per simulated s; RTF = 1 / cost" if clock == "wall"
          else "cost = CPU s of this process per simulated s; RTF = 1 / cost")
    print(f"{'n':>5} {'cost s/sim s':>12} {'RTF':>7} {'ms/robot/sim s':>14} {'setup s':>8} {'contacts':>8}"
          f"{'  baseline cost   speed-up' if base_pkg else ''}")
    for impl in (base_pkg, None) if base_pkg else (None,):      # warm-up: imports, shape files
        formation_run(ns[0], t1, impl, options=options if impl is None else None)
    for n in ns:
        mine, theirs = [], []
        for _ in range(max(1, repeat)):
            for impl, out in ((base_pkg, theirs), (None, mine)) if base_pkg else ((None, mine),):
                b = formation_run(n, t2, impl, options=options if impl is None else None, mark=t1, split=split,
                                  params=params if impl is None else None)
                out.append({"cost": b[key], "setup_s": b["cpu_s"] - b["cost"] * b["span_s"],
                            "contacts": b["contacts"], "converged": b["converged"], "split": b.get("split"),
                            "m2_s": b["m2_s"], "cpu_to_end_s": b["cpu_from_mark_s"], "asleep": b["asleep"]})
        cost = float(np.median([r["cost"] for r in mine]))
        row = {"n": n, "cost_s_per_sim_s": cost, "rtf": 1.0 / cost, "cost_per_robot_ms": 1e3 * cost / n,
               "setup_s": float(np.median([r["setup_s"] for r in mine])),
               "contacts": mine[-1]["contacts"], "costs": [r["cost"] for r in mine],
               **{k: [r[k] for r in mine] for k in ("m2_s", "cpu_to_end_s", "asleep")}}
        extra = ""
        if base_pkg:
            bcost = float(np.median([r["cost"] for r in theirs]))
            ratios = [b["cost"] / a["cost"] for a, b in zip(mine, theirs)]
            row["baseline"] = {"cost_s_per_sim_s": bcost, "costs": [r["cost"] for r in theirs],
                               "contacts": theirs[-1]["contacts"], "speedup_median": float(np.median(ratios)),
                               **{k: [r[k] for r in theirs] for k in ("m2_s", "cpu_to_end_s")},
                               "speedups": ratios}
            extra = f"  {bcost:>12.3f}   x{np.median(ratios):.2f}"
        print(f"{n:>5} {cost:>12.3f} {1 / cost:>6.2f}x {1e3 * cost / n:>14.2f} {row['setup_s']:>8.2f} "
              f"{row['contacts']:>8}{extra}", flush=True)
        if split:
            for label, runs in (("this", mine), ("baseline", theirs)) if base_pkg else (("this", mine),):
                # CPU s per simulated s -> ms per control period of fig5_star.toml's dt = 0.1 s
                ms = {k: float(np.median([r["split"][k] for r in runs])) * 1e3 * 0.1 for k in ("physics", "world", "outside")}
                row.setdefault("split_ms_per_period", {})[label] = ms
                print(f"      {label}: ms per control period: stepSimulation {ms['physics']:.3f}, rest of the world's step "
                      f"{ms['world']:.3f}, outside it {ms['outside']:.3f}", flush=True)
        rows.append(row)
    return rows


def tracking_errors(profile: str, physics_hz: float, settings: BulletSettings) -> dict:
    """Relative error of achieved vs commanded (v, omega) in steady state, one robot."""
    prof = robot_profile(profile)
    r, b = prof.wheel_radius, prof.wheel_separation
    v0 = 0.9 * prof.v_max
    om0 = 0.5 * prof.omega_max
    cases = {"straight": (v0, 0.0), "turn": (0.0, om0), "arc": (0.5 * v0, 0.5 * v0 / (4 * r_body(prof)))}
    out = {}
    for name, (v, om) in cases.items():
        world = BulletWorld(prof, dt=0.1, physics_hz=physics_hz, settings=settings)
        try:
            world.reset(np.zeros((1, 2)), np.zeros(1))
            wl, wr = (v - om * b / 2) / r, (v + om * b / 2) / r
            for _ in range(10):  # 1 s to reach steady state
                world.step_wheels(wl, wr)
            vs, oms = [], []
            for _ in range(20):
                world.step_wheels(wl, wr)
                a, w = world.body_velocities()
                vs.append(a[0])
                oms.append(w[0])
        finally:
            world.close()
        va, oa = float(np.mean(vs)), float(np.mean(oms))
        out[name] = {
            "v_cmd": v, "v": va, "omega_cmd": om, "omega": oa,
            "v_err": (va - v) / v if v else va / prof.v_max,
            "omega_err": (oa - om) / om if om else oa / prof.omega_max,
        }
    return out


def r_body(prof) -> float:
    return prof.r_body


def other_mode(args, options: dict, versus: dict) -> int:
    """--step-order, --loading or --formation: run it, print its final JSON line."""
    if args.step_order:
        clients, robots = (4, 20) if args.quick else args.step_order
        row = step_order(clients, robots, 1 if args.quick else max(3, args.repeat))
        print(json.dumps({"benchmark": "physics_speed", "mode": "step_order", **row}))
        return 0
    if args.rest_levers:
        quick = args.quick and args.n == [10, 50, 200, 350]
        rows = rest_levers([20] if quick else args.n, args.shapes, range(args.seed_from, args.seed_from + (
            1 if quick else args.seeds)), (0.5, 1.5) if quick else args.timeouts, options, args.runs)
        print(json.dumps({"benchmark": "physics_speed", "mode": "rest_levers", "options": options, "load_average":
                          list(os.getloadavg()), "runs": rows}))
        return 0
    if args.at_rest:
        quick = args.quick and args.n == [10, 50, 200, 350]
        ns = [20] if quick else args.n
        rows = at_rest(ns, args.shapes, 3.0 if quick else args.timeouts[1], options, args.seeds)
        cost = sleep_cost(20 if quick else 50, 5 if quick else 30, 1 if quick else max(3, args.repeat))
        print(json.dumps({"benchmark": "physics_speed", "mode": "at_rest", "options": options, "at_rest": rows,
                          "sleep_cost": cost}))
        return 0
    if args.loading:
        ns = [10, 100] if args.quick and args.n == [10, 50, 200, 350] else args.n
        rows = loading(ns, args.profile, options, args.repeat)
        print(json.dumps({"benchmark": "physics_speed", "mode": "loading", "profile": args.profile,
                          "options": options, "loading": rows}))
        return 0
    base_pkg = load_checkout(args.baseline) if args.baseline else None
    timeouts = [0.3, 0.8] if args.quick else args.timeouts
    ns = [10] if args.quick and args.n == [10, 50, 200, 350] else args.n
    if versus:
        rows = versus_speed(ns, timeouts, args.repeat, options, versus, key_values(args.params))
    else:
        rows = formation_speed(ns, timeouts, args.repeat, base_pkg, options, args.split, key_values(args.params),
                               args.clock)
    try:
        load = list(os.getloadavg())
    except OSError:
        load = None
    print(json.dumps({"benchmark": "physics_speed", "mode": "formation", "timeouts": timeouts,
                      "options": options, "params": key_values(args.params), "versus": versus, "baseline": args.baseline, "clock": args.clock, "load_average": load,
                      "formation": rows}))
    return 0


def make_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short runs (about 1/4 of the time)")
    ap.add_argument("--n", type=int, nargs="*", default=[10, 50, 200, 350])
    ap.add_argument("--profile", default="turtlebot3-burger")
    ap.add_argument("--physics-hz", type=float, default=100.0)
    ap.add_argument("--polling", choices=["physics", "control"], default="physics")
    ap.add_argument("--no-merge", action="store_true", help="keep fixed links separate")
    ap.add_argument("--iterations", type=int, default=10)
    ap.add_argument("--no-tracking", action="store_true")
    ap.add_argument("--repeat", type=int, default=1,
                    help="run each n this many times and keep the fastest run (shared machine)")
    ap.add_argument("--formation", action="store_true",
                    help="time real formation runs (run_scenario), loading taken out by two timeouts")
    ap.add_argument("--timeouts", type=float, nargs=2, default=[1.0, 4.0], metavar=("T1", "T2"))
    ap.add_argument("--split", action="store_true",
                    help="with --formation: CPU ms per control period in stepSimulation, the world's step, the rest")
    ap.add_argument("--clock", choices=("cpu", "wall"), default="cpu",
                    help="with --formation --baseline: cost in this process's CPU s (default) or in wall-clock s "
                         "(use wall with --set workers=K: the workers' CPU is not this process's)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a BulletSettings option for this tree's world (repeatable), e.g. solver_batch=256")
    ap.add_argument("--params", action="append", default=[], metavar="KEY=VALUE",
                    help="with --formation: a [params] key of this tree's runs (repeatable), e.g. hold_radius=0.02")
    ap.add_argument("--step-order", type=int, nargs=2, metavar=("CLIENTS", "ROBOTS"),
                    help="cost of stepping independent clients client by client against round-robin")
    ap.add_argument("--loading", action="store_true",
                    help="time making a world and loading n robots (CPU ms per robot), fresh and again")
    ap.add_argument("--at-rest", action="store_true",
                    help="robot-time at rest in formation runs (to --timeouts' T2 or M2), and a sleeping robot's cost")
    ap.add_argument("--rest-levers", action="store_true",
                    help="formation runs to M2: the law as is, hold_radius = 0.02, and that with sleep_at_rest")
    ap.add_argument("--shapes", nargs="*", default=["star"], help="with --at-rest, --rest-levers: the shapes")
    ap.add_argument("--runs", default="abc", help="with --rest-levers: which of the runs a, b, c")
    ap.add_argument("--seed-from", type=int, default=0, help="with --rest-levers: the first seed")
    ap.add_argument("--seeds", type=int, default=1, help="with --at-rest: seeds 0 .. SEEDS - 1")
    ap.add_argument("--versus", action="append", default=[], metavar="KEY=VALUE",
                    help="with --formation: A/B of this tree's options, B adds these (e.g. workers=2)")
    ap.add_argument("--baseline", metavar="DIR",
                    help="another checkout to compare with: runs alternate, RTF ratios printed")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    options, versus = key_values(args.set), key_values(args.versus)
    if args.step_order or args.loading or args.formation or args.at_rest or args.rest_levers:
        # --physics-hz and --iterations, when not the defaults, set this tree's world there too
        for key, value, default in (("physics_hz", args.physics_hz, 100.0),
                                    ("solver_iterations", args.iterations, 10)):
            if value != default:
                options.setdefault(key, value)
        return other_mode(args, options, versus)
    base = load_baseline(args.baseline) if args.baseline else None
    settings = BulletSettings(contact_polling=args.polling, merge_fixed_links=not args.no_merge,
                              solver_iterations=args.iterations, **options)
    scale = 0.25 if args.quick else 1.0
    rows = []
    print(f"profile {args.profile}, physics {args.physics_hz:g} Hz, {args.iterations} solver "
          f"iterations, contact polling every {args.polling} step, merge_fixed_links="
          f"{settings.merge_fixed_links}")
    print(f"{'n':>5} {'sim s':>6} {'wall s':>7} {'RTF':>7} {'RTF cpu':>8} {'load s':>7} "
          f"{'1st step s':>10} {'contacts':>8} {'tilt deg':>8}")
    def show(row, label=""):
        print(f"{row['n']:>5} {row['sim_s']:>6.1f} {row['wall_s']:>7.2f} {row['rtf']:>6.2f}x "
              f"{row['rtf_cpu']:>7.2f}x {row['load_s']:>7.2f} {row['first_step_s']:>10.2f} "
              f"{row['contact_events']:>8} {row['max_tilt_deg']:>8.2f}{label}", flush=True)

    for n in args.n:
        sim_s = max(1.0, scale * (10.0 if n <= 50 else 4.0 if n <= 200 else 3.0))
        runs, base_runs = [], []
        for _ in range(max(1, args.repeat)):
            if base is not None:
                base_runs.append(run_speed(n, sim_s, args.profile, settings, args.physics_hz,
                                           impl=base))
            runs.append(run_speed(n, sim_s, args.profile, settings, args.physics_hz))
        row = max(runs, key=lambda r: r["rtf"])
        row["rtf_all_runs"] = [r["rtf"] for r in runs]
        if base is not None:
            brow = max(base_runs, key=lambda r: r["rtf"])
            ratios = [a["rtf"] / b["rtf"] for a, b in zip(runs, base_runs)]
            cpu_ratios = [a["rtf_cpu"] / b["rtf_cpu"] for a, b in zip(runs, base_runs)]
            row["baseline"] = {"rtf": brow["rtf"], "rtf_cpu": brow["rtf_cpu"],
                               "rtf_all_runs": [r["rtf"] for r in base_runs],
                               "contact_events": brow["contact_events"],
                               "ratio_of_best": row["rtf"] / brow["rtf"],
                               "ratio_median": float(np.median(ratios)), "ratios": ratios,
                               "cpu_ratio_median": float(np.median(cpu_ratios))}
            show(brow, "  (baseline)")
            show(row, f"  (this: x{row['rtf'] / brow['rtf']:.3f} best/best, "
                      f"x{np.median(ratios):.3f} median of pairs, cpu x{np.median(cpu_ratios):.3f})")
        else:
            show(row)
        rows.append(row)
    try:
        load = list(os.getloadavg())
    except OSError:
        load = None
    print(f"load average at the end: {load}")
    result = {"profile": args.profile, "load_average": load, "repeat": args.repeat, "physics_hz": args.physics_hz, "polling": args.polling,
              "baseline": args.baseline,
              "merge_fixed_links": settings.merge_fixed_links,
              "solver_iterations": args.iterations, "speed": rows}
    if not args.no_tracking:
        tr = {}
        for prof in ("turtlebot3-burger", "paper-sim"):
            tr[prof] = tracking_errors(prof, args.physics_hz, settings)
            for case, e in tr[prof].items():
                print(f"tracking {prof:18s} {case:8s} v {e['v']:+.4f} (cmd {e['v_cmd']:+.4f}, "
                      f"err {100 * e['v_err']:+.2f}%)  omega {e['omega']:+.4f} "
                      f"(cmd {e['omega_cmd']:+.4f}, err {100 * e['omega_err']:+.2f}%)")
        result["tracking"] = tr
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    from pool import run_main
    run_main(main)

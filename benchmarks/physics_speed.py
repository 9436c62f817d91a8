"""Real-time factor of the bullet world (simulated s per wall s), wheels and contact sensing on.

    python benchmarks/physics_speed.py            # n = 10, 50, 200, 350 + tracking errors
    python benchmarks/physics_speed.py --quick    # shorter runs
    python benchmarks/physics_speed.py --n 200 --profile paper-sim --polling control
    python benchmarks/physics_speed.py --repeat 5 --baseline /tmp/old   # A/B against another checkout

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
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from checkout import load_checkout  # noqa: E402  (benchmarks/checkout.py)
from swarm_bullet.robots import robot_profile  # noqa: E402
from swarm_bullet.worlds.bullet import BulletSettings, BulletWorld  # noqa: E402


def grid(n: int, spacing: float = 0.6) -> np.ndarray:
    side = int(np.ceil(np.sqrt(n)))
    ij = np.stack(np.divmod(np.arange(n), side), axis=1).astype(float)
    return (ij - (side - 1) / 2) * spacing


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


def main(argv: list[str] | None = None) -> int:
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
    ap.add_argument("--baseline", metavar="DIR",
                    help="another checkout to compare with: runs alternate, RTF ratios printed")
    args = ap.parse_args(argv)
    base = load_baseline(args.baseline) if args.baseline else None
    settings = BulletSettings(contact_polling=args.polling, merge_fixed_links=not args.no_merge,
                              solver_iterations=args.iterations)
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
    raise SystemExit(main())

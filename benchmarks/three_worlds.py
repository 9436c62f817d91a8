"""The same trials in the three worlds: kinematic (eq. (1)), unicycle (the differential-drive model
without physics) and bullet (wheeled robots in pybullet). The gap kinematic -> unicycle is what the
nonholonomic constraint costs; unicycle -> bullet is what physics costs.

    python benchmarks/three_worlds.py                  # Fig. 5 shapes, n = 50, seeds 0-4, three worlds
    python benchmarks/three_worlds.py --quick          # star, n = 12, one seed, 20 s

Prints one line per (shape, world): converged / trials, median and max M2, contacts (worlds that
sense them), the smallest distance between two robots, wall time per control step; then the
unicycle / kinematic step-time ratio of the world alone (`world.step` on the same commands, measured
alternately) and a final JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import replace

import numpy as np

from pool import map_jobs  # benchmarks/pool.py

WORLD_NAMES = ("kinematic", "unicycle", "bullet")
SHAPES = ("star", "forbidden", "crossed-arrow", "dna")


def _trial(job):
    shape, world, n, seed, timeout = job
    from swarm_bullet.runner import run_scenario
    from swarm_bullet.scenario import load_scenario

    sc = load_scenario("fig5_star.toml", seed=seed)
    sc = replace(sc, world=world, n=n, record_every=1e9, name=f"{shape}-{world}-{n}",
                 stages=(replace(sc.stages[0], shape=shape, timeout=timeout),))
    summary, _ = run_scenario(sc, progress=False)
    st = summary["stages"][0]
    steps = max(1, round(summary["sim_time_s"] / summary["dt"]))
    return {"shape": shape, "world": world, "seed": seed, "converged": st["converged"],
            "m2": st["convergence_time_s"], "contacts": st["robot_contacts"], "min_dist": st["min_pair_distance_m"],
            "wall_s": summary["wall_time_s"], "ms_per_step": 1e3 * summary["wall_time_s"] / steps}


def world_step_ratio(n: int, repeats: int = 5, steps: int = 200) -> dict:
    """Step time of the unicycle world over the kinematic one, alone, on the same random commands
    (alternating runs; the median of the per-pair ratios)."""
    from swarm_bullet.robots import ROBOT_PROFILES
    from swarm_bullet.worlds.kinematic import KinematicWorld
    from swarm_bullet.worlds.unicycle import UnicycleWorld

    rng = np.random.default_rng(0)
    side = int(np.ceil(np.sqrt(n)))
    start = 0.8 * np.c_[np.arange(n) % side, np.arange(n) // side].astype(float)
    commands = rng.normal(0.0, 1.0, (steps, n, 2))
    worlds = {"kinematic": KinematicWorld(0.1), "unicycle": UnicycleWorld(ROBOT_PROFILES["paper-sim"], 0.1)}
    times = {k: [] for k in worlds}
    for _ in range(repeats):
        for name, world in worlds.items():
            world.reset(start, np.zeros(n))
            t0 = time.perf_counter()
            for f in commands:
                world.step(f)
            times[name].append((time.perf_counter() - t0) / steps)
    ratios = [u / k for u, k in zip(times["unicycle"], times["kinematic"])]
    return {"n": n, "kinematic_us": round(1e6 * float(np.median(times["kinematic"])), 1),
            "unicycle_us": round(1e6 * float(np.median(times["unicycle"])), 1),
            "ratio": round(float(np.median(ratios)), 2)}


def make_parser() -> argparse.ArgumentParser:
    """The command line (tests/test_doc_commands.py parses the documented commands with it)."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--shapes", default=",".join(SHAPES))
    ap.add_argument("--worlds", default=",".join(WORLD_NAMES))
    ap.add_argument("--n", type=int, default=50)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--timeout", type=float, default=200.0)
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--quick", action="store_true", help="star, n = 12, one seed, 20 s per trial")
    return ap


def main(argv=None) -> int:
    ap = make_parser()
    args = ap.parse_args(argv)
    if args.quick:
        args.shapes, args.n, args.seeds, args.timeout, args.workers = "star", 12, 1, 20.0, 1
    shapes, worlds = args.shapes.split(","), args.worlds.split(",")
    jobs = [(s, w, args.n, seed, args.timeout) for s in shapes for w in worlds for seed in range(args.seeds)]
    t0 = time.perf_counter()
    results = map_jobs(_trial, jobs, args.workers)
    wall = time.perf_counter() - t0
    print(f"{'shape':<14}{'world':<11}{'conv':>7}{'med M2':>9}{'max M2':>9}{'contacts':>10}{'min dist':>10}{'ms/step':>9}")
    cells = []
    fmt = lambda v: "-" if v is None else f"{v:.1f}"  # noqa: E731
    for s in shapes:
        for w in worlds:
            rs = [r for r in results if r["shape"] == s and r["world"] == w]
            m2 = [r["m2"] for r in rs if r["converged"]]
            contacts = None if rs[0]["contacts"] is None else sum(r["contacts"] for r in rs)
            cell = {"shape": s, "world": w, "converged": len(m2), "total": len(rs),
                    "median_m2_s": float(np.median(m2)) if m2 else None, "max_m2_s": max(m2) if m2 else None,
                    "contacts": contacts, "min_pair_distance_m": min(r["min_dist"] for r in rs),
                    "ms_per_step": round(float(np.median([r["ms_per_step"] for r in rs])), 2)}
            cells.append(cell)
            print(f"{s:<14}{w:<11}{len(m2):>3}/{len(rs):<3}{fmt(cell['median_m2_s']):>9}{fmt(cell['max_m2_s']):>9}"
                  f"{'-' if contacts is None else contacts:>10}{cell['min_pair_distance_m']:>10.3f}"
                  f"{cell['ms_per_step']:>9.2f}")
    ratio = world_step_ratio(args.n, repeats=2 if args.quick else 5, steps=50 if args.quick else 200)
    print(f"world.step alone at n = {ratio['n']}: kinematic {ratio['kinematic_us']} us, unicycle "
          f"{ratio['unicycle_us']} us, ratio {ratio['ratio']}")
    print(f"wall time {wall:.1f} s with {args.workers} worker(s)")
    print(json.dumps({"benchmark": "three_worlds", "n": args.n, "seeds": args.seeds, "timeout_s": args.timeout,
                      "wall_s": round(wall, 1), "world_step": ratio, "cells": cells}))
    return 0


if __name__ == "__main__":
    from pool import run_main
    run_main(main)

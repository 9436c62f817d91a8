"""Reproduce the paper's Fig. 5(c) (and 5(a,b) statistics): convergence of the mean-shift law over
many seeds, in the kinematic world, the pybullet world, or both side by side.

    python benchmarks/fig5.py                              # dna, n = 50..350, 20 seeds (Fig. 5c)
    python benchmarks/fig5.py --shapes star,forbidden,crossed-arrow,dna --n 200   # Fig. 5(a,b)
    python benchmarks/fig5.py --variant literal --seeds 5  # the paper's equations as printed
    python benchmarks/fig5.py --quick                      # 3 seeds, n = 50 and 125
    python benchmarks/fig5.py --params '{"slide_below": 0}'   # an ablation: any law parameter
    python benchmarks/fig5.py --world kinematic,bullet --seeds 5   # both worlds, paired table
    python benchmarks/fig5.py --world bullet --shapes forbidden --controllers meanshift,task-swap  # Fig. 6(c)

Prints one line per cell (world, controller, shape, n, converged/total, median and max M2, median
M2/bound, min pair distance, robot-robot contacts, median wall time per trial), a paired table when
both worlds ran (median M2 in each, their ratio), and a final JSON line; draws a box plot of M2
against n (--plot, default fig5c.png).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np

from swarm_bullet.errors import InputError
from swarm_bullet.scenario import controller_params, load_scenario


def _scenario(job):
    """The scenario of one trial: fig5_dna.toml with the job's world, controller, shape, n, seed, start,
    timeout and law parameters."""
    world, controller, shape, n, seed, variant, start, timeout, extra = job
    sc = load_scenario("fig5_dna.toml", seed=seed)
    sc = replace(sc, world=world, controller=controller)
    stage = replace(sc.stages[0], shape=shape, timeout=timeout)
    params = dict(sc.params)
    if variant:
        params["variant"] = variant
    params.update(extra)
    return replace(sc, n=n, stages=(stage,), start=start, params=params, record_every=1e9, name=f"{shape}-{n}")


def _trial(job):
    world, controller, shape, n, seed = job[:5]
    from swarm_bullet.runner import run_scenario

    summary, _ = run_scenario(_scenario(job), progress=False)
    st = summary["stages"][0]
    return {"world": world, "controller": controller, "contacts": st["robot_contacts"],
            "shape": shape, "n": n, "seed": seed, "converged": st["converged"], "m2": st["convergence_time_s"],
            "bound": st["lower_bound_s"], "min_dist": st["min_pair_distance_m"], "final_m1": st["final_m1"],
            "wall_s": summary["wall_time_s"]}


def fmt(v) -> str:
    """A figure with one decimal, or "-" when there is none."""
    return "-" if v is None else f"{v:.1f}"


def make_parser() -> argparse.ArgumentParser:
    """The command line (tests/test_doc_commands.py parses the documented commands with it)."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--world", default="kinematic", help="kinematic, bullet, or both: kinematic,bullet")
    ap.add_argument("--controllers", default="meanshift", help="comma list, e.g. meanshift,task-swap")
    ap.add_argument("--seed-start", type=int, default=0)
    ap.add_argument("--trial-lines", action="store_true", help="print each trial as a JSON line when done")
    ap.add_argument("--shapes", default="dna")
    ap.add_argument("--n", default="50,125,200,275,350")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--variant", choices=["improved", "literal"], default=None)
    ap.add_argument("--start", default="around")
    ap.add_argument("--timeout", type=float, default=200.0)
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--plot", default="fig5c.png")
    ap.add_argument("--params", default="{}", help="JSON overrides of the law's parameters for every trial "
                    "(ablations), e.g. '{\"slide_below\": 0}'")
    ap.add_argument("--quick", action="store_true", help="3 seeds, n = 50 and 125")
    return ap


def parse_args(argv=None) -> argparse.Namespace:
    """The command line, with --quick applied."""
    ap = make_parser()
    args = ap.parse_args(argv)
    if args.quick:
        args.seeds, args.n = 3, "50,125"
    for w in args.world.split(","):
        if w not in ("kinematic", "bullet"):
            ap.error(f"--world: {w!r} is not kinematic or bullet")
    return args


def run_trials(jobs: list, workers: int, trial_lines: bool) -> tuple[list[dict], float]:
    """Every job in a process pool, in order; the results and the wall time."""
    t0 = time.perf_counter()
    results = []
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        tqdm = None
    with ProcessPoolExecutor(max_workers=workers) as pool:
        it = pool.map(_trial, jobs)
        if tqdm is not None:
            it = tqdm(it, total=len(jobs), desc="trials", disable=not sys.stderr.isatty())
        for r in it:
            results.append(r)
            if trial_lines:
                print(json.dumps({"trial": r}), flush=True)
    return results, time.perf_counter() - t0


def summarise(results: list[dict], worlds: list, controllers: list, shapes: list, ns: list) -> list[dict]:
    """One cell per (world, controller, shape, n), each printed as a line of the table."""
    print(f"{'world':<10}{'controller':<11}{'shape':<14}{'n':>5}{'conv':>9}{'med M2':>9}{'max M2':>9}"
          f"{'med M2/bound':>14}{'min dist':>10}{'med M1':>9}{'contacts':>9}{'wall s':>8}")
    cells = []
    for w, c, s, n in [(w, c, s, n) for w in worlds for c in controllers for s in shapes for n in ns]:
        rs = [r for r in results if r["shape"] == s and r["n"] == n and r["world"] == w
              and r["controller"] == c]
        conv = [r for r in rs if r["converged"]]
        m2 = [r["m2"] for r in conv]
        ratio = [r["m2"] / r["bound"] for r in conv if r["bound"] > 0]
        contacts = [r["contacts"] for r in rs if r["contacts"] is not None]
        cell = {"world": w, "controller": c, "shape": s, "n": n, "converged": len(conv), "total": len(rs),
                "robot_contacts": sum(contacts) if contacts else None,
                "median_wall_s": float(np.median([r["wall_s"] for r in rs])),
                "median_m2_s": float(np.median(m2)) if m2 else None, "max_m2_s": max(m2) if m2 else None,
                "median_m2_over_bound": float(np.median(ratio)) if ratio else None,
                "min_pair_distance_m": min(r["min_dist"] for r in rs),
                "median_final_m1": float(np.median([r["final_m1"] for r in rs]))}
        cells.append(cell)
        print(f"{w:<10}{c:<11}{s:<14}{n:>5}{len(conv):>5}/{len(rs):<3}{fmt(cell['median_m2_s']):>9}"
              f"{fmt(cell['max_m2_s']):>9}{fmt(cell['median_m2_over_bound']):>14}"
              f"{cell['min_pair_distance_m']:>10.3f}{100 * cell['median_final_m1']:>8.1f}%"
              f"{'-' if cell['robot_contacts'] is None else cell['robot_contacts']:>9}"
              f"{cell['median_wall_s']:>8.1f}")
    return cells


def print_paired(cells: list[dict], worlds: list, controllers: list, shapes: list, ns: list) -> None:
    """The kinematic / bullet table of median M2, when both worlds ran."""
    print("\n| controller | shape | n | M2 kinematic (s) | M2 bullet (s) | bullet / kinematic | "
          "bullet contacts | bullet wall s per trial |")
    print("|---|---|---|---|---|---|---|---|")
    for c in controllers:
        for s in shapes:
            for n in ns:
                k, b = (next(x for x in cells if x["world"] == w and x["controller"] == c
                             and x["shape"] == s and x["n"] == n) for w in worlds)
                if k["median_m2_s"] and b["median_m2_s"]:
                    ratio = f"{b['median_m2_s'] / k['median_m2_s']:.2f}"
                else:
                    ratio = "-"
                print(f"| {c} | {s} | {n} | {fmt(k['median_m2_s'])} ({k['converged']}/{k['total']}) | "
                      f"{fmt(b['median_m2_s'])} ({b['converged']}/{b['total']}) | {ratio} | "
                      f"{b['robot_contacts']} | {b['median_wall_s']:.0f} |")


def plot(results: list[dict], args: argparse.Namespace, worlds: list, controllers: list, shapes: list,
         ns: list) -> None:
    """Box plots of M2 against n, one per shape (the last world, the first controller)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(shapes), figsize=(5 * len(shapes), 4), squeeze=False)
    for ax, s in zip(axes[0], shapes):
        data = [[r["m2"] for r in results if r["shape"] == s and r["n"] == n and r["converged"]
                 and r["world"] == worlds[-1] and r["controller"] == controllers[0]] for n in ns]
        ax.boxplot(data, tick_labels=[str(n) for n in ns])
        ax.set_xlabel("number of robots n")
        ax.set_ylabel("convergence time M2 (s)")
        ax.set_title(f"{s}: {args.variant or 'improved'}, start {args.start}, {worlds[-1]} world")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.plot, dpi=110)
    print(f"box plot: {args.plot}")


def main(argv=None) -> int:
    """Bad --params (JSON, keys, values) raise InputError before any trial runs (pool.run_main: one line)."""
    args = parse_args(argv)
    try:
        extra = json.loads(args.params)
    except json.JSONDecodeError as e:
        raise InputError(f"--params must be a JSON object, got {args.params!r} ({e})") from None
    if not isinstance(extra, dict):
        raise InputError(f"--params must be a JSON object, got {args.params!r}")
    shapes = args.shapes.split(",")
    ns = [int(x) for x in args.n.split(",")]
    worlds = args.world.split(",")
    controllers = args.controllers.split(",")
    seeds = range(args.seed_start, args.seed_start + args.seeds)
    # the slow cells first (bullet, large n), so that the pool stays busy to the end
    jobs = [(w, c, s, n, seed, args.variant, args.start, args.timeout, extra) for w in worlds for c in controllers
            for s in shapes for n in ns for seed in seeds]
    # and seed by seed, so that a run cut short still covers every cell
    jobs.sort(key=lambda j: (j[0] != "bullet", j[4], -j[3]))
    first = {}                                       # one trial per (world, controller): its parameters
    for job in jobs:                                 # checked before any trial runs
        first.setdefault(job[:2], job)
    for job in first.values():
        controller_params(_scenario(job))
    results, wall = run_trials(jobs, args.workers, args.trial_lines)
    cells = summarise(results, worlds, controllers, shapes, ns)
    if len(worlds) == 2:
        print_paired(cells, worlds, controllers, shapes, ns)
    print(f"wall time {wall:.1f} s with {args.workers} worker(s)")
    if args.plot:
        plot(results, args, worlds, controllers, shapes, ns)
    print(json.dumps({"benchmark": "fig5", "worlds": worlds, "controllers": controllers,
                      "variant": args.variant or "improved", "start": args.start,
                      "seeds": args.seeds, "params": extra, "wall_s": round(wall, 1), "cells": cells}))
    return 0


if __name__ == "__main__":
    from pool import run_main
    run_main(main)

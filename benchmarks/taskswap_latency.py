"""Where the paper's 8x-18x comes from: task-swap's grid reading of ref. [10] at several message
latencies, against the mean-shift law and the continuous reading, on Fig. 6's shape (forbidden).

    python benchmarks/taskswap_latency.py                          # the latency sweep, n = 50..350, 10 seeds
    python benchmarks/taskswap_latency.py --settings meanshift,continuous,k1 --seeds 20   # Fig. 6(c)
    python benchmarks/taskswap_latency.py --quick                  # a few seconds: n = 20, 1 seed

A setting is `meanshift`, `continuous` (task-swap as it reads by default), `kK` (task-swap,
motion = "grid", handshake_cycles = K, a message round every control cycle) or `kK@P` (the same with
one message round every P seconds). Every trial is scenarios/fig5_forbidden.toml (kinematic world,
paper-sim robot, start "around") with that controller, n and seed. Trials are appended to --csv as
they finish; a rerun skips the trials already there. Prints, per setting and n, converged/total,
median M2, its ratio to meanshift's median M2, and the smallest pair distance, then a JSON line.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

from swarm_bullet.scenario import load_scenario

FIELDS = ("setting", "n", "seed", "converged", "m2", "min_dist", "sim_s", "wall_s")


def setting_params(setting: str) -> tuple[str, dict]:
    """(controller, [params]) of a setting name."""
    if setting in ("meanshift", "hungarian"):
        return setting, {}
    if setting == "continuous":
        return "task-swap", {}
    if not setting.startswith("k"):
        raise SystemExit(f"unknown setting {setting!r}: meanshift, continuous, kK or kK@P")
    cycles, _, period = setting[1:].partition("@")
    params = {"motion": "grid", "handshake_cycles": int(cycles)}
    if period:
        params["message_period"] = float(period)
    return "task-swap", params


def trial(job: tuple) -> dict:
    setting, n, seed, timeout = job
    from swarm_bullet.runner import run_scenario

    controller, params = setting_params(setting)
    sc = load_scenario("fig5_forbidden.toml", seed=seed)
    sc = replace(sc, controller=controller, params=params, n=n, record_every=1e9, name=f"{setting}-{n}",
                 stages=(replace(sc.stages[0], timeout=timeout),))
    summary, _ = run_scenario(sc, progress=False)
    st = summary["stages"][0]
    return {"setting": setting, "n": n, "seed": seed, "converged": st["converged"],
            "m2": st["convergence_time_s"], "min_dist": st["min_pair_distance_m"],
            "sim_s": st["sim_time_s"], "wall_s": summary["wall_time_s"]}


def read_rows(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        r["n"], r["seed"] = int(r["n"]), int(r["seed"])
        r["converged"] = r["converged"] == "True"
        r["m2"] = float(r["m2"]) if r["m2"] not in ("", "None") else None
        r["min_dist"] = float(r["min_dist"])
    return rows


def table(rows: list[dict], settings: list[str], ns: list[int]) -> list[dict]:
    """Per setting and n: converged/total, median M2, ratio to meanshift's median M2, min distance."""
    out = []
    ref = {}
    for n in ns:
        ms = [r["m2"] for r in rows if r["setting"] == "meanshift" and r["n"] == n and r["converged"]]
        ref[n] = float(np.median(ms)) if ms else None
    for s in settings:
        for n in ns:
            cell = [r for r in rows if r["setting"] == s and r["n"] == n]
            if not cell:
                continue
            m2 = [r["m2"] for r in cell if r["converged"]]
            med = float(np.median(m2)) if m2 else None
            out.append({"setting": s, "n": n, "converged": sum(r["converged"] for r in cell), "trials": len(cell),
                        "median_m2_s": med, "max_m2_s": max(m2) if m2 else None,
                        "over_meanshift": round(med / ref[n], 2) if med and ref.get(n) else None,
                        "min_dist_m": min(r["min_dist"] for r in cell)})
    return out


def make_parser() -> argparse.ArgumentParser:
    """The command line (tests/test_doc_commands.py parses the documented commands with it)."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--settings", default="meanshift,continuous,k1,k2,k5,k10,k1@1")
    ap.add_argument("--n", default="50,125,200,275,350")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--timeout", type=float, default=3000.0, help="s of simulated time per trial")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--csv", default=None,
                    help="trials, appended as they finish (default taskswap_latency.csv; --quick: a fresh temporary file)")
    ap.add_argument("--quick", action="store_true", help="n = 20, 1 seed, a short timeout (a few seconds)")
    return ap


def main(argv=None) -> int:
    ap = make_parser()
    args = ap.parse_args(argv)
    if args.quick:
        args.settings, args.n, args.seeds, args.timeout = "meanshift,continuous,k1,k2@0.3", "20", 1, 150.0
    settings = args.settings.split(",")
    for s in settings:
        setting_params(s)
    ns = [int(x) for x in args.n.split(",")]
    if args.csv is None and args.quick:
        with tempfile.TemporaryDirectory() as tmp:
            return run(args, settings, ns, Path(tmp) / "quick.csv")
    return run(args, settings, ns, Path(args.csv or "taskswap_latency.csv"))


def run(args, settings: list[str], ns: list[int], path: Path) -> int:
    rows = read_rows(path)
    done = {(r["setting"], r["n"], r["seed"]) for r in rows}
    jobs = [(s, n, seed, args.timeout) for n in ns for seed in range(args.first_seed, args.first_seed + args.seeds)
            for s in settings if (s, n, seed) not in done]
    new = not path.is_file()
    with open(path, "a", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=FIELDS)
        if new:
            writer.writeheader()
        pool = ProcessPoolExecutor(args.workers) if args.workers > 1 else None
        results = pool.map(trial, jobs) if pool else map(trial, jobs)
        for row in results:
            writer.writerow(row)
            fh.flush()
            rows.append({**row, "m2": row["m2"]})
            print(f"  {row['setting']:>10} n={row['n']:<4} seed={row['seed']:<3} converged={row['converged']} "
                  f"M2={row['m2']} min_dist={row['min_dist']} wall={row['wall_s']}s", file=sys.stderr, flush=True)
        if pool:
            pool.shutdown()
    wanted = {(s, n) for s in settings for n in ns}
    rows = [r for r in rows if (r["setting"], r["n"]) in wanted
            and args.first_seed <= r["seed"] < args.first_seed + args.seeds]
    summary = table(rows, settings, ns)
    print(f"{'setting':>10} {'n':>4} {'conv':>7} {'median M2 s':>12} {'max M2 s':>9} {'/ meanshift':>11} {'min dist m':>10}")
    for c in summary:
        med = "-" if c["median_m2_s"] is None else f"{c['median_m2_s']:.1f}"
        mx = "-" if c["max_m2_s"] is None else f"{c['max_m2_s']:.1f}"
        ratio = "-" if c["over_meanshift"] is None else f"{c['over_meanshift']:.2f}x"
        print(f"{c['setting']:>10} {c['n']:>4} {c['converged']:>3}/{c['trials']:<3} {med:>12} {mx:>9} {ratio:>11} "
              f"{c['min_dist_m']:>10.3f}")
    print(json.dumps({"benchmark": "taskswap_latency", "cells": summary}))
    return 0


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from pool import run_main
    run_main(main)

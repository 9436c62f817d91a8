"""The law under real conditions: each fault of [faults] alone, then all together, against fault-free.

    python benchmarks/faults.py                        # four Fig. 5 shapes, n = 200, seeds 0-9, kinematic
    python benchmarks/faults.py --world unicycle       # the same in another world
    python benchmarks/faults.py --demo-only            # only R -> A -> L in the bullet world
    python benchmarks/faults.py --quick                # star, n = 20, one seed; one demo stage
    python benchmarks/faults.py --failures --shapes star,dna --seeds 40   # scenarios/faults_failures.toml
    python benchmarks/faults.py --conditions "latency 0.3 s" --late-fields hop_count --seeds 6 --no-demo
                                                       # latency on the hop counts only (a diagnostic)
    python benchmarks/faults.py --controller task-swap --conditions "fault-free,all with radio 1.2 m" --no-demo
                                                       # a baseline under the same faults (a reference)

Conditions (the stated values): latency 0.3 s; clock jitter 0.2; radio range 1.5 m (r_s is 1.7 m);
bursty loss (20 % loss, mean burst 5 cycles); a 3 cm localisation bias; 5 robots rebooting at t = 12 s;
then all of these at once; all but the radio; and a 1.2 m radio, alone and with the rest. Prints
converged / trials, median M2 and its ratio to fault-free, the smallest distance between two robots,
per shape and condition. Under a bias the law is told the fixes' known
error (`params.localisation_margin` = the bias; without it bodies overlap by up to 2 x the bias).

Then the paper's experiment, R -> A -> L with 10 TurtleBot3 Burgers in the bullet world
(scenarios/ral.toml), under the experiment's own conditions: 10 Hz control, 0.1 s latency, 5 mm
localisation noise, 20 % clock jitter; per seed each stage's M2 and the contacts. A final JSON line
holds every figure.

`--controller`: another controller of the package with its own paper-sim preset (`--params` then override
its parameters). A controller that declares no broadcast state (`hungarian`, `task-swap`: its handshakes
complete within one cycle) cannot take the faults that act on messages; they are left out of every
condition for it (`MESSAGE_FAULTS`, printed), and the localisation rule applies only where the
controller has a `localisation_margin`.

`--failures`: instead, the shipped `faults_failures` scenario (10 % of the robots fail at t = 10 s,
220 targets for n = 200) with each shape, over the seeds: converged / trials, median and max M2,
and for each trial that did not converge, whether working robots were left off a target or the held
targets fell into pieces.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import fields, replace

import numpy as np

from pool import map_jobs  # benchmarks/pool.py

SHAPES = ("star", "forbidden", "crossed-arrow", "dna")
CONDITIONS = {
    "fault-free": {},
    "latency 0.3 s": {"latency": 0.3},
    "clock jitter 0.2": {"clock_jitter": 0.2},
    "comm range 1.5 m": {"comm_range": 1.5},
    "bursty loss 0.2 x5": {"message_loss": 0.2, "loss_burst": 5.0},
    "bias 3 cm": {"localisation_bias": 0.03},
    "5 reboots at 12 s": {"robot_reboots": [{"t": 12.0, "count": 5}]},
}
CONDITIONS["all together"] = {k: v for c in CONDITIONS.values() for k, v in c.items()}
CONDITIONS["all but the radio"] = {k: v for k, v in CONDITIONS["all together"].items() if k != "comm_range"}
CONDITIONS["comm range 1.2 m"] = {"comm_range": 1.2}
CONDITIONS["all with radio 1.2 m"] = {**CONDITIONS["all together"], "comm_range": 1.2}
#: with a localisation bias b the robots are told it (params.localisation_margin = b): the pairwise bound then
#: keeps 2 b more air between two bodies as sensed, which covers the pair's error (each fix off by up to b)
LOCALISATION_RULE = "params.localisation_margin = faults.localisation_bias"
EXPERIMENT = {"latency": 0.1, "localisation_noise": 0.005, "clock_jitter": 0.2}
#: faults that act on broadcasts: a controller without broadcast state cannot take them (--controller)
MESSAGE_FAULTS = ("latency", "message_loss", "loss_burst")
#: a reference condition, not run by default: what the faults that need no messages cost (every controller can
#: take them)
CONDITIONS["all with radio 1.2 m without latency or loss"] = {
    k: v for k, v in CONDITIONS["all with radio 1.2 m"].items() if k not in MESSAGE_FAULTS}
DEFAULT_CONDITIONS = [c for c in CONDITIONS if c != "all with radio 1.2 m without latency or loss"]


def message_faults_left_out(controller: str) -> tuple[str, ...]:
    """The fault keys `controller` cannot take (it declares no broadcast state), left out of its conditions."""
    from swarm_bullet.controllers import CONTROLLERS

    return () if CONTROLLERS[controller].broadcast_fields else MESSAGE_FAULTS


def _trial(job):
    shape, condition, world, n, seed, timeout, overrides, late_fields, *controller = job
    from swarm_bullet.controllers import CONTROLLERS
    from swarm_bullet.faults import parse_faults
    from swarm_bullet.faults_injector import FaultInjector
    from swarm_bullet.runner import run_scenario
    from swarm_bullet.scenario import load_scenario

    FaultInjector.late_fields = late_fields          # --late-fields (None: every broadcast field is late)
    controller = controller[0] if controller else "meanshift"
    sc = load_scenario("fig5_star.toml", seed=seed, overrides={"controller": controller})
    left_out = message_faults_left_out(controller)
    faults = parse_faults({k: v for k, v in CONDITIONS[condition].items() if k not in left_out}, n,
                          "benchmarks/faults.py")
    params = dict(sc.params)
    told = "localisation_margin" in {f.name for f in fields(CONTROLLERS[controller].params_type)}
    if faults.localisation_bias > 0 and told:       # the law is told the fixes' known error (LOCALISATION_RULE)
        params["localisation_margin"] = faults.localisation_bias
    params.update(overrides)
    sc = replace(sc, world=world, n=n, record_every=1e9, faults=faults, name=f"{shape}-{condition}", params=params,
                 stages=(replace(sc.stages[0], shape=shape, timeout=timeout),))
    summary, _ = run_scenario(sc, progress=False)
    st = summary["stages"][0]
    return {"shape": shape, "condition": condition, "seed": seed, "converged": st["converged"],
            "m2": st["convergence_time_s"], "min_dist": st["min_pair_distance_m"], "contacts": st["robot_contacts"],
            "wall_s": summary["wall_time_s"]}


def _demo(job):
    seed, stages = job
    from swarm_bullet.faults import parse_faults
    from swarm_bullet.runner import run_scenario
    from swarm_bullet.scenario import load_scenario

    sc = load_scenario("ral", seed=seed)
    sc = replace(sc, record_every=1e9, faults=parse_faults(EXPERIMENT, sc.n, "benchmarks/faults.py"),
                 stages=sc.stages[:stages])
    summary, _ = run_scenario(sc, progress=False)
    return {"seed": seed, "converged": summary["converged"],
            "m2": [s["convergence_time_s"] for s in summary["stages"]],
            "contacts": sum(s["robot_contacts"] or 0 for s in summary["stages"]),
            "min_dist": min(s["min_pair_distance_m"] for s in summary["stages"]), "wall_s": summary["wall_time_s"]}


def _failure_trial(job):
    shape, seed, timeout, overrides = job
    from scipy.spatial import cKDTree

    from swarm_bullet import runner
    from swarm_bullet.metrics import connected_parts
    from swarm_bullet.scenario import load_scenario
    from swarm_bullet.shapes import make_shape

    sc = load_scenario("faults_failures", seed=seed)
    sc = replace(sc, record_every=1e9, params={**sc.params, **overrides},
                 stages=(replace(sc.stages[0], shape=shape, timeout=timeout),))
    run = runner._prepare(sc)
    stage = sc.stages[0]
    world = runner.make_world(sc, dt=run.step_dt)
    try:
        st = runner._start_stage(run, world, 0, make_shape(stage.shape, stage.targets or sc.n, stage.spacing))
        m2, final = runner._control_loop(run, world, st, stage, False)
    finally:
        world.close()
    d, k = cKDTree(st.targets).query(final)
    on = d <= stage.tolerance
    working = run.faults.active
    return {"shape": shape, "seed": seed, "converged": m2 is not None, "m2": m2,
            "working_off_target": int((working & ~on).sum()),
            "held_parts": int(connected_parts(st.targets[np.unique(k[on])], stage.spacing)) if on.sum() > 1 else 1}


def _failures(args, params) -> list[dict]:
    """--failures: the faults_failures scenario per shape and seed; prints and returns one row per shape."""
    shapes = args.shapes.split(",")
    jobs = [(s, seed, args.timeout, params) for s in shapes
            for seed in range(args.first_seed, args.first_seed + args.seeds)]
    results = map_jobs(_failure_trial, jobs, args.workers)
    rows = []
    print(f"{'shape':<14}{'conv':>7}{'med M2':>9}{'max M2':>9}  not converged (seed: working robots off target, held parts)")
    for s in shapes:
        rs = [r for r in results if r["shape"] == s]
        m2 = [r["m2"] for r in rs if r["converged"]]
        bad = [r for r in rs if not r["converged"]]
        row = {"shape": s, "converged": len(m2), "total": len(rs),
               "median_m2_s": float(np.median(m2)) if m2 else None, "max_m2_s": max(m2) if m2 else None,
               "not_converged": [{k: r[k] for k in ("seed", "working_off_target", "held_parts")} for r in bad]}
        rows.append(row)
        med = "-" if row["median_m2_s"] is None else f"{row['median_m2_s']:.1f}"
        mx = "-" if row["max_m2_s"] is None else f"{row['max_m2_s']:.1f}"
        text = ", ".join(f"{r['seed']}: {r['working_off_target']}, {r['held_parts']}" for r in bad) or "none"
        print(f"{s:<14}{len(m2):>3}/{len(rs):<3}{med:>9}{mx:>9}  {text}")
    return rows


def _table(results, shapes, conditions) -> list[dict]:
    print(f"{'shape':<14}{'condition':<22}{'conv':>7}{'med M2':>9}{'x free':>8}{'min dist':>10}")
    cells = []
    for s in shapes:
        free = [r["m2"] for r in results if r["shape"] == s and r["condition"] == "fault-free" and r["converged"]]
        free_median = float(np.median(free)) if free else None
        for c in conditions:
            rs = [r for r in results if r["shape"] == s and r["condition"] == c]
            m2 = [r["m2"] for r in rs if r["converged"]]
            median = float(np.median(m2)) if m2 else None
            ratio = None if median is None or not free_median else round(median / free_median, 2)
            cell = {"shape": s, "condition": c, "converged": len(m2), "total": len(rs), "median_m2_s": median,
                    "m2_over_fault_free": ratio, "min_pair_distance_m": min(r["min_dist"] for r in rs),
                    "m2_per_seed_s": [r["m2"] if r["converged"] else None for r in sorted(rs, key=lambda r: r["seed"])]}
            cells.append(cell)
            print(f"{s:<14}{c:<22}{len(m2):>3}/{len(rs):<3}{'-' if median is None else f'{median:.1f}':>9}"
                  f"{'-' if ratio is None else f'{ratio:.2f}':>8}{cell['min_pair_distance_m']:>10.3f}")
    return cells


def _late_fields(text: str | None) -> frozenset | None:
    """--late-fields as a set of the law's broadcast fields (None: every field is late)."""
    if text is None:
        return None
    from swarm_bullet.controllers.meanshift import SPEC

    names = frozenset(x.strip() for x in text.split(",") if x.strip())
    unknown = sorted(names - set(SPEC.broadcast_fields))
    if unknown:
        raise SystemExit(f"unknown broadcast field(s) {unknown}; known: {list(SPEC.broadcast_fields)}")
    return names


def make_parser() -> argparse.ArgumentParser:
    """The command line (tests/test_doc_commands.py parses the documented commands with it)."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--shapes", default=",".join(SHAPES))
    ap.add_argument("--conditions", default=",".join(DEFAULT_CONDITIONS), help="comma-separated names of CONDITIONS "
                    "(default: all but the reference condition without latency or loss)")
    ap.add_argument("--world", default="kinematic")
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=0, help="seeds first-seed .. first-seed + seeds - 1")
    ap.add_argument("--late-fields", default=None, help="comma-separated broadcast fields of the law "
                    "(meanshift.SPEC.broadcast_fields): with latency only these arrive late, the others on time "
                    "(a diagnostic: which broadcasts the latency costs time through)")
    ap.add_argument("--timeout", type=float, default=200.0)
    ap.add_argument("--demo-seeds", type=int, default=10)
    ap.add_argument("--demo-only", action="store_true")
    ap.add_argument("--no-demo", action="store_true")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--params", default="{}", help="JSON overrides of the law's parameters (ablations), "
                    "applied after the localisation rule")
    ap.add_argument("--controller", default="meanshift", help="the controller to run (a reference: its own "
                    "paper-sim preset; message faults left out where it has no broadcasts)")
    ap.add_argument("--failures", action="store_true", help="the faults_failures scenario (m > n) per shape and seed")
    ap.add_argument("--quick", action="store_true", help="star, n = 20, one seed, 30 s; the demo's first stage")
    return ap


def main(argv=None) -> int:
    ap = make_parser()
    args = ap.parse_args(argv)
    if args.failures:
        t0 = time.perf_counter()
        if args.quick:
            args.shapes, args.seeds, args.timeout, args.workers = "star", 1, 12.0, 1
        rows = _failures(args, json.loads(args.params))
        print(json.dumps({"benchmark": "faults", "mode": "failures", "seeds": args.seeds, "timeout_s": args.timeout,
                          "params": json.loads(args.params), "wall_s": round(time.perf_counter() - t0, 1),
                          "failures": rows}))
        return 0
    demo_stages = 3
    if args.quick:
        args.shapes, args.n, args.seeds, args.timeout, args.workers = "star", 20, 1, 30.0, 1
        args.conditions, args.demo_seeds, demo_stages = "fault-free,all together", 1, 1
    shapes, conditions = args.shapes.split(","), args.conditions.split(",")
    unknown = sorted(set(conditions) - set(CONDITIONS))
    if unknown:
        raise SystemExit(f"unknown condition(s) {unknown}; known: {list(CONDITIONS)}")
    if "fault-free" not in conditions:
        conditions = ["fault-free"] + conditions
    params = json.loads(args.params)
    late = _late_fields(args.late_fields)
    left_out = message_faults_left_out(args.controller)
    if left_out:
        print(f"controller {args.controller}: no broadcast state, so every condition leaves out {list(left_out)}")
    t0 = time.perf_counter()
    cells, demo = [], []
    if not args.demo_only:
        jobs = [(s, c, args.world, args.n, seed, args.timeout, params, late, args.controller) for s in shapes
                for c in conditions for seed in range(args.first_seed, args.first_seed + args.seeds)]
        cells = _table(map_jobs(_trial, jobs, args.workers), shapes, conditions)
    if not args.no_demo:
        demo = map_jobs(_demo, [(seed, demo_stages) for seed in range(args.demo_seeds)], args.workers)
        print(f"R -> A -> L, bullet, 10 Hz, latency {EXPERIMENT['latency']} s, localisation noise "
              f"{1000 * EXPERIMENT['localisation_noise']:.0f} mm, clock jitter {EXPERIMENT['clock_jitter']}:")
        for r in demo:
            stages = " / ".join("-" if m is None else f"{m:.1f}" for m in r["m2"])
            print(f"  seed {r['seed']}: converged {r['converged']}, M2 per stage {stages} s, contacts {r['contacts']}, "
                  f"min distance {r['min_dist']:.3f} m")
        ok = sum(r["converged"] for r in demo)
        worst = max((m for r in demo for m in r["m2"] if m is not None), default=None)
        print(f"  {ok}/{len(demo)} converged; longest stage {worst} s; contacts {sum(r['contacts'] for r in demo)}")
    wall = time.perf_counter() - t0
    print(f"wall time {wall:.1f} s with {args.workers} worker(s)")
    print(json.dumps({"benchmark": "faults", "controller": args.controller, "faults_left_out": list(left_out),
                      "world": args.world, "n": args.n, "seeds": args.seeds,
                      "first_seed": args.first_seed, "late_fields": None if late is None else sorted(late),
                      "timeout_s": args.timeout, "wall_s": round(wall, 1), "params": params,
                      "localisation_rule": LOCALISATION_RULE, "cells": cells,
                      "demo_world": "bullet", "demo_faults": EXPERIMENT, "demo": demo}))
    return 0


if __name__ == "__main__":
    from pool import run_main
    run_main(main)

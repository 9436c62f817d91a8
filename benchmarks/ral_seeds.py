"""The R -> A -> L demo over many seeds (the paper's Sec. IV.B experiment, in the bullet world).

    python benchmarks/ral_seeds.py              # seeds 0..9
    python benchmarks/ral_seeds.py --seeds 3
    python benchmarks/ral_seeds.py --quick      # one seed, the first stage cut to 5 s (a smoke run)
    python benchmarks/ral_seeds.py --set physics_hz=50 --set solver_iterations=20 --params hold_radius=0.02

Prints per seed the M2 of each stage and the robot-robot contacts, then totals and a JSON line.
Goal (the paper's experiment): every stage converges, M2 per stage under 40 s, zero contacts.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace

from pool import key_values

from swarm_bullet.runner import run_scenario
from swarm_bullet.scenario import load_scenario


def make_parser() -> argparse.ArgumentParser:
    """The command line (tests/test_doc_commands.py parses the documented commands with it)."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--world", default=None, help="override the world (kinematic for a quick comparison)")
    ap.add_argument("--quick", action="store_true", help="one seed, one stage of 5 s")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a [bullet] key of every run (repeatable), e.g. accel_limit=4.9")
    ap.add_argument("--params", action="append", default=[], metavar="KEY=VALUE",
                    help="a [params] key of every run (repeatable), e.g. hold_radius=0.02")
    return ap


def main(argv=None) -> int:
    ap = make_parser()
    args = ap.parse_args(argv)
    if args.quick:
        args.seeds = 1
    bullet, params = key_values(args.set, "--set"), key_values(args.params, "--params")
    rows = []
    for seed in range(args.seeds):
        sc = load_scenario("ral", seed=seed)
        if args.world:
            sc = replace(sc, world=args.world)
        sc = replace(sc, bullet={**sc.bullet, **bullet}, params={**sc.params, **params})
        if args.quick:
            sc = replace(sc, stages=(replace(sc.stages[0], timeout=5.0),))
        summary, _ = run_scenario(sc, progress=False)
        stages = summary["stages"]
        row = {"seed": seed, "converged": summary["converged"],
               "m2_s": [s["convergence_time_s"] for s in stages],
               "contacts": [s["robot_contacts"] for s in stages],
               "min_pair_distance_m": min(s["min_pair_distance_m"] for s in stages),
               "wall_s": summary["wall_time_s"]}
        rows.append(row)
        m2 = " ".join("  -  " if t is None else f"{t:5.1f}" for t in row["m2_s"])
        print(f"seed {seed:2d}: M2 R/A/L {m2} s  contacts {row['contacts']}  min dist "
              f"{row['min_pair_distance_m']:.3f} m  wall {row['wall_s']:.1f} s", flush=True)
    all_m2 = [t for r in rows for t in r["m2_s"] if t is not None] or [float("nan")]
    n_stages = sum(len(r["m2_s"]) for r in rows)
    contacts = sum(c or 0 for r in rows for c in r["contacts"])
    print(f"stages converged {len(all_m2)}/{n_stages}; max M2 {max(all_m2):.1f} s; "
          f"under 40 s: {sum(t < 40 for t in all_m2)}/{n_stages}; robot-robot contacts {contacts}")
    print(json.dumps({"benchmark": "ral_seeds", "bullet": bullet, "params": params, "rows": rows, "max_m2_s": max(all_m2), "contacts": contacts}))
    return 0


if __name__ == "__main__":
    from pool import run_main
    run_main(main)

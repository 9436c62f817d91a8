"""Large swarms in the kinematic world: convergence, peak memory and wall time.

    python benchmarks/scale.py                     # forbidden, n = 1000
    python benchmarks/scale.py --n 2000 --timeout 300
    python benchmarks/scale.py --quick             # n = 100, 30 s (a smoke test)

Recording is decimated (`--record-every` s of simulated time between frames and M1 samples), so
memory stays bounded: frames are float32, n x 2 per recorded instant, not every step of every robot.
Prints the summary figures and a JSON line; peak memory is the process's maximum resident set.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
from dataclasses import replace

from swarm_bullet.runner import run_scenario
from swarm_bullet.scenario import load_scenario


def make_parser() -> argparse.ArgumentParser:
    """The command line (tests/test_doc_commands.py parses the documented commands with it)."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--shape", default="forbidden")
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--timeout", type=float, default=300.0)
    ap.add_argument("--record-every", type=float, default=2.0)
    ap.add_argument("--quick", action="store_true", help="n = 100, 30 s of simulated time")
    return ap


def main(argv=None) -> int:
    ap = make_parser()
    args = ap.parse_args(argv)
    if args.quick:
        args.n, args.timeout = 100, 30.0
    sc = load_scenario("fig5_forbidden", seed=args.seed)
    sc = replace(sc, n=args.n, record_every=args.record_every, name=f"scale-{args.shape}-{args.n}",
                 stages=(replace(sc.stages[0], shape=args.shape, timeout=args.timeout),))
    summary, rec = run_scenario(sc, progress=sys.stderr.isatty())
    st = summary["stages"][0]
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    frames_mb = sum(f.nbytes for f in rec.positions) / 1e6
    print(f"{args.shape} n = {args.n}: converged {st['converged']}, M2 = {st['convergence_time_s']} s, "
          f"bound {st['lower_bound_s']:.1f} s, final M1 {100 * st['final_m1']:.2f}%, min distance "
          f"{st['min_pair_distance_m']:.3f} m; wall {summary['wall_time_s']:.1f} s for {summary['sim_time_s']:.1f} "
          f"sim s; peak memory {peak_mb:.0f} MB (recorded frames {frames_mb:.1f} MB)")
    print(json.dumps({"benchmark": "scale", "shape": args.shape, "n": args.n, "seed": args.seed,
                      "converged": st["converged"], "m2_s": st["convergence_time_s"], "bound_s": st["lower_bound_s"],
                      "final_m1": st["final_m1"], "min_pair_distance_m": st["min_pair_distance_m"],
                      "wall_s": summary["wall_time_s"], "peak_mb": round(peak_mb, 1), "frames_mb": round(frames_mb, 2)}))
    return 0


if __name__ == "__main__":
    from pool import run_main
    run_main(main)

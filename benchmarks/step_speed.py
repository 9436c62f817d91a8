"""Wall time per control step (controller + kinematic world) against swarm size.

    python benchmarks/step_speed.py            # n = 50, 200, 350, 1000, 2000
    python benchmarks/step_speed.py --quick    # n = 50, 200, 350

Robots are placed as they are mid-run (most on targets of a dna lattice, some around it), the
controller and world are stepped `--steps` times, and the median step time is reported together
with the per-robot cost (microseconds per robot per step) so the scaling can be read as a ratio.
This is repeated `--repeat` times (default 7), round robin over the n values, and the fastest median
per n is reported (the others are slowed by whatever else the machine runs); the JSON line also has
every repeat's median.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from swarm_bullet.controllers import CONTROLLERS, Sensed
from swarm_bullet.placement import start_positions
from swarm_bullet.shapes import make_shape
from swarm_bullet.worlds.kinematic import KinematicWorld


def _setup(n: int, shape: str = "dna"):
    spec = CONTROLLERS["meanshift"]
    params = spec.make_params("paper-sim", {})
    targets = make_shape(shape, n, 1.0).targets
    rng = np.random.default_rng(0)
    start, _ = start_positions(targets, n, 0, "around")
    # mid-run: 80% of robots near targets, the rest where they started
    on = rng.random(n) < 0.8
    positions = np.where(on[:, None], targets + rng.normal(0, 0.1, targets.shape), start)
    return spec, params, targets, positions


def _median_step(spec, params, targets, positions, steps: int) -> float:
    n = len(positions)
    rng = np.random.default_rng(0)
    world = KinematicWorld(0.1)
    world.reset(positions, np.zeros(n))
    state = spec.init(n, targets, params, np.random.default_rng(0))
    times = []
    for k in range(steps + 5):
        t0 = time.perf_counter()
        v, state = spec.step(Sensed(world.positions, targets, 0.1, k * 0.1), state, params, rng)
        world.step(v)
        if k >= 5:
            times.append(time.perf_counter() - t0)
    return float(np.median(times))


def measure_all(ns: list[int], steps: int, repeat: int = 1) -> list[dict]:
    """Round robin: each repeat times every n once, so a slow spell of the machine hits all n alike
    rather than one n's every repeat. Reports the fastest of the `repeat` medians per n."""
    setups = {n: _setup(n) for n in ns}
    medians = {n: [] for n in ns}
    for _ in range(repeat):
        for n in ns:
            medians[n].append(_median_step(*setups[n], steps))
    rows = []
    for n in ns:
        med = min(medians[n])
        rows.append({"n": n, "median_ms": round(med * 1e3, 3), "us_per_robot": round(med * 1e6 / n, 2),
                     "repeat_medians_ms": [round(m * 1e3, 3) for m in medians[n]]})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", default="50,200,350,1000,2000")
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--repeat", type=int, default=7, help="repeats per n; the fastest median is reported")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    ns = [50, 200, 350] if args.quick else [int(x) for x in args.n.split(",")]
    rows = measure_all(ns, args.steps, repeat=args.repeat)
    print(f"{'n':>6}{'ms/step':>10}{'us/robot':>10}{'vs n=' + str(ns[0]):>10}")
    for r in rows:
        print(f"{r['n']:>6}{r['median_ms']:>10.3f}{r['us_per_robot']:>10.2f}{r['us_per_robot'] / rows[0]['us_per_robot']:>10.2f}")
    print(json.dumps({"benchmark": "step_speed", "rows": rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Wall time per control step (controller + kinematic world) against swarm size.

    python benchmarks/step_speed.py                        # n = 50, 200, 350, 1000, 2000
    python benchmarks/step_speed.py --quick                # n = 50, 200, 350
    python benchmarks/step_speed.py --baseline /tmp/old    # A/B against another checkout
    python benchmarks/step_speed.py --baseline /tmp/a,/tmp/b   # against two checkouts, all timed in turn

Robots are placed as they are mid-run (most on targets of a dna lattice, some around it), the
controller and world are stepped `--steps` times, and the median step time is reported together
with the per-robot cost (microseconds per robot per step) so the scaling can be read as a ratio.
This is repeated `--repeat` times (default 7), round robin over the n values, and the fastest median
per n is reported (the others are slowed by whatever else the machine runs); the JSON line also has
every repeat's median.

``--baseline DIR`` loads the controller and kinematic world of another checkout (``DIR/swarm_bullet``,
e.g. ``git worktree add /tmp/old COMMIT``) and times it alternately with this one, from the same
positions, and prints the ratio this / baseline per n (of the fastest medians, and the median of the
per-repeat ratios): on a shared machine single timings swing by +-30 %, the ratio much less.
Several checkouts, comma-separated, are each timed right after this one in every repeat.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from checkout import load_checkout  # noqa: E402  (benchmarks/checkout.py)
from swarm_bullet.placement import start_positions  # noqa: E402
from swarm_bullet.shapes import make_shape  # noqa: E402

THIS = "swarm_bullet"


def _start(n: int, shape: str = "dna") -> tuple[np.ndarray, np.ndarray]:
    """Targets and mid-run positions: 80 % of the robots near targets, the rest where they started."""
    targets = make_shape(shape, n, 1.0).targets
    rng = np.random.default_rng(0)
    start, _ = start_positions(targets, n, 0, "around")
    on = rng.random(n) < 0.8
    return targets, np.where(on[:, None], targets + rng.normal(0, 0.1, targets.shape), start)


def _median_step(package: str, targets: np.ndarray, positions: np.ndarray, steps: int) -> float:
    """Median wall time of one control step (controller + world) of the swarm_bullet in `package`."""
    controllers = importlib.import_module(package + ".controllers")
    kinematic = importlib.import_module(package + ".worlds.kinematic")
    spec = controllers.CONTROLLERS["meanshift"]
    params = spec.make_params("paper-sim", {})
    n = len(positions)
    rng = np.random.default_rng(0)
    world = kinematic.KinematicWorld(0.1)
    world.reset(positions, np.zeros(n))
    state = spec.init(n, targets, params, np.random.default_rng(0))
    times = []
    for k in range(steps + 5):
        t0 = time.perf_counter()
        v, state = spec.step(controllers.Sensed(world.positions, targets, 0.1, k * 0.1), state, params, rng)
        world.step(v)
        if k >= 5:
            times.append(time.perf_counter() - t0)
    return float(np.median(times))


def measure_all(ns: list[int], steps: int, repeat: int = 1, baseline: str | list[str] | None = None) -> list[dict]:
    """Round robin: each repeat times every n once (and the baselines right after), so a slow spell of
    the machine hits all n alike rather than one n's every repeat. Fastest of the medians per n.
    `baseline`: the package name(s) of other checkouts (load_checkout)."""
    starts = {n: _start(n) for n in ns}
    baselines = [baseline] if isinstance(baseline, str) else list(baseline or [])
    packages = [THIS] + baselines
    medians = {(pkg, n): [] for pkg in packages for n in ns}
    for _ in range(repeat):
        for n in ns:
            for pkg in packages:
                medians[pkg, n].append(_median_step(pkg, *starts[n], steps))
    rows = []
    for n in ns:
        med = min(medians[THIS, n])
        row = {"n": n, "median_ms": round(med * 1e3, 3), "us_per_robot": round(med * 1e6 / n, 2),
               "repeat_medians_ms": [round(m * 1e3, 3) for m in medians[THIS, n]]}
        versus = []
        for other in baselines:
            base = medians[other, n]
            versus.append({"baseline_median_ms": round(min(base) * 1e3, 3), "ratio_of_best": round(med / min(base), 3),
                           "ratio_median": round(float(np.median(np.array(medians[THIS, n]) / np.array(base))), 3)})
        if versus:
            row.update(versus[0])                                           # the first baseline, as with one
            row["baselines"] = versus
        rows.append(row)
    return rows


def make_parser() -> argparse.ArgumentParser:
    """The command line (tests/test_doc_commands.py parses the documented commands with it)."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", default="50,200,350,1000,2000")
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--repeat", type=int, default=7, help="repeats per n; the fastest median is reported")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--baseline", metavar="DIR", help="another checkout to compare with (ratios printed)")
    return ap


def main(argv=None) -> int:
    ap = make_parser()
    args = ap.parse_args(argv)
    ns = [50, 200, 350] if args.quick else [int(x) for x in args.n.split(",")]
    dirs = args.baseline.split(",") if args.baseline else []
    baselines = [load_checkout(d, name=f"swarm_bullet_baseline{k or ''}", need="controllers/meanshift.py").__name__
                 for k, d in enumerate(dirs)]
    rows = measure_all(ns, args.steps, repeat=args.repeat, baseline=baselines)
    if len(dirs) > 1:
        print("baselines: " + ", ".join(f"{k + 1} = {d}" for k, d in enumerate(dirs)))
    header = f"{'n':>6}{'ms/step':>10}{'us/robot':>10}{'vs n=' + str(ns[0]):>10}"
    for k in range(len(dirs)):
        tag = "" if len(dirs) == 1 else f" {k + 1}"
        header += f"{'base' + tag + ' ms':>13}{'this/base' + tag:>13}{'(median)':>10}"
    print(header)
    for r in rows:
        line = f"{r['n']:>6}{r['median_ms']:>10.3f}{r['us_per_robot']:>10.2f}{r['us_per_robot'] / rows[0]['us_per_robot']:>10.2f}"
        for b in r.get("baselines", []):
            line += f"{b['baseline_median_ms']:>13.3f}{b['ratio_of_best']:>13.3f}{b['ratio_median']:>10.3f}"
        print(line)
    print(json.dumps({"benchmark": "step_speed", "baseline": args.baseline, "rows": rows}))
    return 0


if __name__ == "__main__":
    from pool import run_main
    run_main(main)

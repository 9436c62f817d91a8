"""The `swarm-bullet` command line.

Every user mistake raises InputError; main() prints it as ``error: ...`` on stderr and exits 2,
with no traceback and no output file left behind.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time

import numpy as np

from .errors import InputError
from .outputs import atomic_file, check_out_dir, check_out_file, image_formats, out_argument
from .robot_cli import add_robot_commands


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage mistake is an InputError (one `error:` line, exit 2) like any other."""

    def error(self, message: str):
        raise InputError(f"{self.prog}: {message} (see {self.prog} --help)")


def _int_at_least(low: int):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer >= {low}, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"expected an integer >= {low}, got {value}")
        return value

    parse.__name__ = f"integer >= {low}"
    return parse


_positive_int = _int_at_least(1)
_seed = _int_at_least(0)


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}") from None
    if not np.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text}")
    return value


def _shape_for(args):
    from .budgets import check_budget
    from .shapes import make_shape

    check_budget("max_targets", args.n, "--n")
    return make_shape(args.shape, args.n, args.spacing)


def _cmd_shapes_list(args) -> None:
    from .shapes import describe_forms

    print(describe_forms())


def _cmd_shapes_export(args) -> None:
    check_out_file(args.out, args.force)
    shape = _shape_for(args)
    with atomic_file(args.out) as tmp:
        np.savetxt(tmp, shape.targets, delimiter=",", header="x,y", comments="", fmt="%.6f")
    print(f"wrote {len(shape.targets)} targets to {args.out}")


def _cmd_shapes_show(args) -> None:
    from .plots import plot_shape

    check_out_file(args.out, args.force, image_formats())
    shape = _shape_for(args)
    with atomic_file(args.out) as tmp:
        plot_shape(shape, tmp)
    print(f"wrote {args.out}")


def _run_and_write(scenario, args, *, gif: bool = False) -> None:
    from .runner import run_scenario, write_outputs

    check_out_dir(args.out, args.force)
    started = time.perf_counter()
    try:
        with native_stdout_to_stderr(args.gui):
            summary, recording = run_scenario(scenario, gui=args.gui)
    except InputError as exc:          # found while running (a shape, the start positions): name file and key
        message = str(exc)
        if not message.startswith(scenario.source):
            message = f"{scenario.source}: {_failing_stage(scenario, message)}{message}"
        raise InputError(message) from None
    _print_stages(summary)
    if gif:
        print(f"writing the figures and run.gif into {args.out}/ ...", flush=True)
    write_outputs(summary, recording, args.out, gif=gif)
    print(f"{'converged' if summary['converged'] else 'NOT converged'}; simulated {summary['sim_time_s']:.1f} s "
          f"in {_seconds(summary['wall_time_s'])} s wall ({_seconds(time.perf_counter() - started)} s with "
          f"loading and the outputs); results in {args.out}/")


def native_stdout_to_stderr(enabled: bool):
    """While on, what C code writes to stdout (file descriptor 1) goes to stderr: pybullet's GUI prints its
    OpenGL vendor from its render thread, at a moment of its own, and stdout keeps only our own lines."""
    if not enabled:
        return contextlib.nullcontext()
    from .worlds.bullet_engine import redirect_fd

    return redirect_fd(1, 2)


def _failing_stage(scenario, message: str) -> str:
    """'stages[i].shape = ...: ' for the stage whose shape raised `message` (on the error path only)."""
    from .shapes import make_shape

    for idx, st in enumerate(scenario.stages):
        try:
            make_shape(st.shape, st.targets or scenario.n, st.spacing)
        except InputError as exc:
            if str(exc) == message:
                return f"stages[{idx}].shape = {st.shape!r}: "
    return ""


def _cmd_run(args) -> None:
    from .scenario import load_scenario

    _run_and_write(load_scenario(args.scenario, seed=args.seed), args)


DEMOS = {"ral": "ral.toml"}


def _cmd_demo(args) -> None:
    from .robot_cli import robot_entry
    from .scenario import load_scenario

    overrides = {"robot": robot_entry(args.robot)} if args.robot is not None else None
    _run_and_write(load_scenario(DEMOS[args.demo], seed=args.seed, overrides=overrides), args, gif=True)


def _cmd_sweep(args) -> int:
    import shutil

    from .report import write_report
    from .sweep import check_scheduler, load_sweep, run_sweep, sweep_status

    if args.scheduler is not None:
        check_scheduler(args.scheduler)            # the address's form first; it is connected to later
    sweep = load_sweep(args.sweep)
    fresh = not args.out.exists()
    path = run_sweep(sweep, args.out, workers=args.workers, scheduler=args.scheduler, force=args.force)
    try:
        status, message = sweep_status(sweep, args.out)
    except InputError:                 # every trial refused its input: nothing of use to keep
        if fresh:
            shutil.rmtree(args.out, ignore_errors=True)
        raise
    print(f"{message} in {path}")
    for written in write_report(args.out):
        print(f"wrote {written}")
    return status


def _cmd_report(args) -> None:
    from .report import write_report

    for written in write_report(args.out):
        print(f"wrote {written}")


def _print_stages(summary: dict) -> None:
    for i, st in enumerate(summary["stages"]):
        m2 = st["convergence_time_s"]
        contacts = "" if st["robot_contacts"] is None else f", robot contacts {st['robot_contacts']}"
        print(f"stage {i + 1} {st['shape']}: " + (f"converged, M2 = {m2:.1f} s" if m2 is not None else "NOT converged")
              + f" (bound {st['lower_bound_s']:.1f} s), final M1 {100 * st['final_m1']:.2f}%, "
              f"min distance {st['min_pair_distance_m']:.3f} m{contacts}")


def _seconds(value: float) -> str:
    """A duration to one decimal, or two below 1 s (a quick run reads 0.04 s, not 0.0 s)."""
    return f"{value:.1f}" if value >= 1 else f"{value:.2f}"


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="swarm-bullet",
        description="Assignment-free mean-shift shape formation for robot swarms (kinematic and pybullet worlds).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    shapes = sub.add_parser("shapes", help="list, export or draw target shapes")
    shapes_sub = shapes.add_subparsers(dest="shapes_command", required=True, metavar="ACTION")
    p = shapes_sub.add_parser("list", help="print the built-in shapes and the accepted forms")
    p.set_defaults(func=_cmd_shapes_list)
    for name, func, suffix, what in (("export", _cmd_shapes_export, "csv", "write the targets of SHAPE to a .csv file"),
                                     ("show", _cmd_shapes_show, "png",
                                      "draw the targets of SHAPE over its outline (the suffix of --out sets the format)")):
        p = shapes_sub.add_parser(name, help=what)
        p.add_argument("shape", metavar="SHAPE", help="a built-in name, text:STRING, or a .png/.jpg/.svg/.json/.csv path")
        p.add_argument("--n", type=_positive_int, required=True, help="number of targets (robots)")
        p.add_argument("--spacing", type=_positive_float, default=1.0, help="minimum target spacing l in m (default 1.0)")
        p.add_argument("--out", required=True, type=out_argument,
                       help=f"output file ({'its suffix sets the format, e.g. ' if name == 'show' else ''}.{suffix})")
        p.add_argument("--force", action="store_true", help="overwrite --out if it exists")
        p.set_defaults(func=func)
    p = sub.add_parser("run", help="run a scenario file and write its results")
    from .scenario import shipped_names

    scenarios, sweeps = shipped_names()
    p.add_argument("scenario", metavar="SCENARIO",
                   help=f"a scenario .toml file, or the name of a shipped one ({', '.join(scenarios)})")
    p.add_argument("--out", required=True, type=out_argument, help="output folder (new or empty; see --force)")
    p.add_argument("--force", action="store_true", help="replace --out's old contents whole if it is not empty")
    p.add_argument("--seed", type=_seed, default=None, help="override the scenario's seed (an integer >= 0)")
    p.add_argument("--gui", action="store_true", help="open pybullet's GUI (bullet world, needs a display)")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("demo", help="run a demo: 'ral' = 10 TurtleBot3-like robots form R, then A, then L (pybullet)")
    p.add_argument("demo", choices=sorted(DEMOS), help="which demo")
    p.add_argument("--out", required=True, type=out_argument, help="output folder (summary, plots, run.gif)")
    p.add_argument("--force", action="store_true", help="replace --out's old contents whole if it is not empty")
    p.add_argument("--seed", type=_seed, default=None, help="random seed for the start positions (default 0)")
    p.add_argument("--gui", action="store_true", help="open pybullet's GUI (needs a display)")
    p.add_argument("--robot", default=None, metavar="ROBOT",
                   help="a robot profile or your .urdf/.urdf.xacro file (default: the demo's turtlebot3-burger)")
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("sweep", help="run a grid of trials (controllers x shapes x n x seeds) in parallel")
    p.add_argument("sweep", metavar="SWEEP", help=f"a sweep .toml file, or the name of a shipped one ({', '.join(sweeps)})")
    p.add_argument("--out", required=True, type=out_argument,
                   help="output folder (trials.csv, series/, figures); a rerun resumes")
    p.add_argument("--force", action="store_true", help="start afresh: replace --out's old contents whole")
    p.add_argument("--workers", type=_positive_int, default=None, help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a Dask distributed cluster, e.g. tcp://127.0.0.1:8786")
    p.set_defaults(func=_cmd_sweep)

    p = sub.add_parser("report", help="draw a sweep's figures and table from DIR/trials.csv")
    p.add_argument("out", metavar="DIR", type=out_argument, help="a sweep's output folder")
    p.set_defaults(func=_cmd_report)

    add_robot_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one command; bad input is one `error:` line on stderr and status 2 (130 if interrupted)."""
    try:
        args = build_parser().parse_args(argv)
        status = args.func(args)
    except InputError as exc:
        print(f"error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    return status or 0


if __name__ == "__main__":
    sys.exit(main())

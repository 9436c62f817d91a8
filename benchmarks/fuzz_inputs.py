"""Hostile input, generated: scenarios, sweep grids and CLI argument lists through `cli.main`.

Each generated input must keep the README's promise: either the command works, or it exits 2 with one
`error:` line that names the file (and key), with no traceback, no output left behind, and a refusal
within REFUSAL_SECONDS using less than REFUSAL_BYTES of memory (tracemalloc peak). The budgets are
lowered for the run (FUZZ_LIMITS) so that an input that is accepted runs in well under a second.

    python benchmarks/fuzz_inputs.py                 # 3 families x --examples (default 2000) inputs
    python benchmarks/fuzz_inputs.py --quick         # 3 x 15, a few seconds

Prints, per family, the inputs tried, held and broken (with the first broken ones), and the worst
refusal time and memory; the last line is JSON. tests/test_hostile.py runs the same properties with
a CI-sized profile.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import tempfile
import time
import tracemalloc
from dataclasses import dataclass, field
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

REFUSAL_SECONDS = 2.0
REFUSAL_BYTES = 200 * 2 ** 20
FUZZ_LIMITS = {"SWARM_BULLET_MAX_ROBOTS": "40", "SWARM_BULLET_MAX_TARGETS": "400", "SWARM_BULLET_MAX_STAGES": "3",
               "SWARM_BULLET_MAX_STEPS_PER_STAGE": "300", "SWARM_BULLET_MAX_TRIALS": "6",
               "SWARM_BULLET_SCHEDULER_TIMEOUT": "0.5", "MPLBACKEND": "Agg"}
TINY = 'name = "tiny"\n[swarm]\nn = 6\n[[stages]]\nshape = "star"\ntimeout = 8.0\n'

# ----------------------------------------------------------------------------- generated values
_INT64 = 2 ** 63 - 1
EDGE_INTS = st.sampled_from([-(2 ** 63), -1, 0, 1, 2, 3, 6, 7, 40, 41, 10 ** 7, _INT64])
NUMBERS = st.one_of(EDGE_INTS, st.integers(-1000, 1000),
                    st.floats(allow_nan=True, allow_infinity=True),
                    st.sampled_from([0.0, -0.0, 1e-9, 1e-300, 0.05, 0.1, 0.5, 1.0, 2.5, 1e9, 1e300]))
# text: shapes the shapes package must refuse itself (counted apart with --skip-shapes-attacks)
SHAPES_ATTACKS = ("\u200b", "\u202e")
WEIRD_TEXT = st.sampled_from(["", " ", "star", "starr", "text:", "text:\u200b", "text:A\u202eB", "text:R",
                              "x" * 5000, "../../etc/passwd", "/dev/zero", "nul\x00byte", "\u00e9\u4e2d",
                              "meanshift", "hungarian", "bullet", "kinematic", "paper-sim", "grid", "beside",
                              "yes", "no", "true", "1"])
TEXT = st.one_of(WEIRD_TEXT, st.text(max_size=12))
SCALARS = st.one_of(NUMBERS, TEXT, st.booleans())
VALUES = st.one_of(SCALARS, st.lists(SCALARS, max_size=3), st.dictionaries(TEXT, SCALARS, max_size=2))

PATHS = ([("seed",), ("name",), ("dt",), ("record_every",), ("world",), ("controller",), ("preset",), ("robot",),
          ("swarm",), ("stages",), ("params",), ("faults",), ("bullet",)]
         + [("swarm", k) for k in ("n", "start", "margin")]
         + [("stages", 0, k) for k in ("shape", "spacing", "timeout", "tolerance", "targets")]
         + [("params", k) for k in ("r_s", "rho_0", "v_max", "sigma", "capture_fraction", "shift_angle",
                                    "self_in_neighbourhood", "variant", "bound_margin")]
         + [("faults", k) for k in ("message_loss", "localisation_noise", "actuator_noise", "robot_failures")]
         + [("bullet", k) for k in ("physics_hz", "k_omega", "wheel_torque", "gui")])
KEYS = st.one_of(st.sampled_from(PATHS), st.tuples(TEXT), st.tuples(st.sampled_from(["swarm", "params"]), TEXT))


def _toml_key(key: str) -> str:
    return json.dumps(key, ensure_ascii=False).replace("\x7f", "\\u007f")


def toml_value(value) -> str:
    """A TOML inline value (bools, ints, floats with nan/inf, strings, arrays, inline tables)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(max(-(2 ** 63), min(_INT64, value)))
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return _toml_key(value)
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return "{" + ", ".join(f"{_toml_key(str(k))} = {toml_value(v)}" for k, v in value.items()) + "}"


def toml_document(table: dict) -> str:
    return "".join(f"{_toml_key(k)} = {toml_value(v)}\n" for k, v in table.items())


def _put(table: dict, path: tuple, value) -> None:
    node = table
    for step in path[:-1]:
        if isinstance(step, int):
            if not isinstance(node, list) or not node or not isinstance(node[0], dict):
                return
            node = node[0]
        else:
            if not isinstance(node.get(step), (dict, list)):
                node[step] = {}
            node = node[step]
    if isinstance(node, dict):
        node[path[-1]] = value


# values that keep the scenario valid, so that some generated inputs are accepted and run
PLAUSIBLE = {("seed",): [3, 2 ** 40], ("dt",): [0.2, 0.05], ("world",): ["kinematic"], ("record_every",): [0.1, 2.0],
             ("controller",): ["hungarian", "task-swap", "mse"], ("swarm", "n"): [1, 8], ("swarm", "start"): ["grid", "beside"],
             ("stages", 0, "spacing"): [0.9], ("stages", 0, "timeout"): [4.0, 30], ("stages", 0, "targets"): [9],
             ("params", "r_s"): [1.8], ("params", "rho_0"): [0.4], ("params", "self_in_neighbourhood"): [True],
             ("faults", "localisation_noise"): [0.01], ("faults", "actuator_noise"): [0.1], ("name",): ["x y"]}


@st.composite
def scenarios(draw) -> tuple[dict, list]:
    """A small valid scenario with 1-3 keys set to generated values (plausible or hostile), and those keys."""
    table = {"name": "fz", "seed": 0, "dt": 0.1, "swarm": {"n": 6}, "stages": [{"shape": "star", "timeout": 8.0}]}
    changed = []
    for _ in range(draw(st.integers(1, 3))):
        if draw(st.integers(0, 3)) == 0:
            path = draw(st.sampled_from(sorted(PLAUSIBLE, key=str)))
            _put(table, path, draw(st.sampled_from(PLAUSIBLE[path])))
        else:
            path = draw(KEYS)
            _put(table, path, draw(VALUES))
        changed.append(path)
    return table, changed


def names_a_key(line: str, paths: list) -> bool:
    """Whether an error line names one of the changed keys (or its table), as written or as repr shows it."""
    words = {str(step) for path in paths for step in path if not isinstance(step, int)}
    words |= {"stages", "swarm.n"}          # a changed key can break the stage or the swarm it sits in
    return any(w[:20] in line or repr(w)[1:21] in line for w in words if w)


@st.composite
def grids(draw) -> dict:
    axes = st.sampled_from(["controller", "shape", "n", "seeds", "world", "dt", "preset", "start", "robot",
                            "params.rho_0", "params.r_s", "faults.message_loss", "bullet.physics_hz",
                            "stages.timeout", "seed", "params.nope", "shapes", "x.y", "params."])
    grid = {draw(axes): draw(st.one_of(st.lists(SCALARS, max_size=3), SCALARS)) for _ in range(draw(st.integers(0, 3)))}
    return {"base": draw(st.sampled_from(["tiny.toml", "tiny.toml", "nowhere.toml", ""])), "grid": grid}


ARG_TOKENS = st.sampled_from(["run", "shapes", "export", "show", "list", "report", "sweep", "demo", "--out", "--n",
                              "--spacing", "--seed", "--force", "--workers", "--scheduler", "--gui", "tiny.toml",
                              "grid.toml", "star", "text:R", "o", "o/x.png", "o/x.csv", "o/x", "", "-1", "0", "3",
                              "1e9", "nan", "taken.csv", "folder", "tcp://127.0.0.1:1", "http://x:1", "--help"])


@st.composite
def argument_lists(draw) -> list[str]:
    head = draw(st.sampled_from([["run", "tiny.toml"], ["shapes", "export", "star"], ["shapes", "show", "star"],
                                 ["shapes", "export", "star", "--n", "5", "--out", "o/x.csv"],
                                 ["report", "folder"], ["sweep", "grid.toml"], []]))
    tail = draw(st.lists(st.one_of(ARG_TOKENS, TEXT), max_size=6))
    argv = head + tail
    if "demo" in argv:                 # the demo is a 30 s bullet run when accepted: keep it a refusal
        argv.append("--nope")
    return argv


# ----------------------------------------------------------------------------- one attempt
@dataclass
class Tally:
    skipped: int = 0           # inputs holding a SHAPES_ATTACKS character, when those are skipped
    tried: int = 0
    held: int = 0
    worked: int = 0
    broken: list = field(default_factory=list)
    slowest_refusal_s: float = 0.0
    peak_refusal_bytes: int = 0
    refusal_times: list = field(default_factory=list)
    slowest_refusal_cpu_s: float = 0.0


def _listing(folder: Path) -> list:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def _workspace(folder: Path) -> None:
    (folder / "tiny.toml").write_text(TINY)
    (folder / "grid.toml").write_text('base = "tiny.toml"\n[grid]\nseeds = 2\n')
    (folder / "taken.csv").write_text("x,y\n")
    (folder / "folder").mkdir()


def _call(argv: list[str], folder: Path, *, traced: bool) -> tuple[int | None, str, str | None, float, int]:
    """(status, stderr, what escaped main or None, (wall s, CPU s), tracemalloc peak bytes) of one CLI call."""
    from swarm_bullet import cli

    err, out = io.StringIO(), io.StringIO()
    cwd = os.getcwd()
    if traced:
        tracemalloc.start()
    t0, c0 = time.perf_counter(), time.process_time()
    status, escaped = None, None
    try:
        os.chdir(folder)
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            try:
                status = cli.main(argv)
            except SystemExit as exc:        # --help
                status = exc.code or 0
    except BaseException as exc:  # noqa: BLE001 - anything escaping main is a broken promise
        escaped = f"{type(exc).__name__}: {str(exc)[:200]}"
    finally:
        os.chdir(cwd)
        seconds = (time.perf_counter() - t0, time.process_time() - c0)
        peak = tracemalloc.get_traced_memory()[1] if traced else 0
        if traced:
            tracemalloc.stop()
    return status, err.getvalue(), escaped, seconds, peak


def attempt(argv: list[str], folder: Path, tally: Tally, *, names: str | None = None, shown: str = "",
            keys: list | None = None) -> None:
    """Run `swarm-bullet argv` in `folder` and score it against the promise (into `tally`).

    A refusal is run twice: once timed, once under tracemalloc for its memory peak."""
    before = _listing(folder)
    status, err, problem, (seconds, cpu), _ = _call(argv, folder, traced=False)
    tally.tried += 1
    lines = [ln for ln in err.splitlines() if ln.strip()]
    if problem is None and status == 2:
        left = sorted(set(_listing(folder)) - set(before))
        peak = _call(argv, folder, traced=True)[4] if not left else 0
        tally.slowest_refusal_s = max(tally.slowest_refusal_s, seconds)
        tally.slowest_refusal_cpu_s = max(tally.slowest_refusal_cpu_s, cpu)
        tally.refusal_times.append(seconds)
        tally.peak_refusal_bytes = max(tally.peak_refusal_bytes, peak)
        if len(lines) != 1 or not lines[0].startswith("error: "):
            problem = f"stderr is not one error line: {err[:300]!r}"
        elif names is not None and names not in lines[0]:
            problem = f"the error does not name {names}: {lines[0][:200]}"
        elif keys is not None and not names_a_key(lines[0], keys):
            problem = f"the error names none of the keys changed ({keys!r:.100}): {lines[0][:200]}"
        elif left:
            problem = f"output left behind: {left[:5]}"
        elif seconds > REFUSAL_SECONDS:
            problem = f"refusal took {seconds:.2f} s"
        elif peak > REFUSAL_BYTES:
            problem = f"refusal peaked at {peak / 2 ** 20:.0f} MB"
    elif problem is None and status != 0:
        problem = f"exit status {status}: {err[:200]!r}"
    if problem is None:
        tally.held += 1
        tally.worked += status == 0
    else:
        tally.broken.append((argv, problem, shown))


def scenario_argv(payload: tuple[dict, list], folder: Path) -> list[str]:
    (folder / "s.toml").write_text(toml_document(payload[0]), encoding="utf-8")
    return ["run", "s.toml", "--out", "out"]


def grid_argv(sweep: dict, folder: Path) -> list[str]:
    (folder / "g.toml").write_text(toml_document({"base": sweep["base"]}) + "[grid]\n"
                                   + toml_document(sweep["grid"]), encoding="utf-8")
    return ["sweep", "g.toml", "--out", "out", "--workers", "1"]


def _families():
    return {"scenarios": (scenarios(), scenario_argv, "s.toml"), "grids": (grids(), grid_argv, "g.toml"),
            "arguments": (argument_lists(), lambda argv, folder: list(argv), None)}


def fuzz(family: str, examples: int, tally: Tally, *, derandomize: bool = False,
         skip_shapes_attacks: bool = False) -> Tally:
    """Feed `examples` generated inputs of `family` through the CLI (Hypothesis), scoring each."""
    strategy, to_argv, names = _families()[family]

    @settings(max_examples=examples, deadline=None, derandomize=derandomize, database=None,
              suppress_health_check=list(HealthCheck))
    @given(strategy)
    def run(payload):
        if skip_shapes_attacks and any(ch in repr(payload) or ch in str(payload) for ch in SHAPES_ATTACKS):
            tally.skipped += 1
            return
        with tempfile.TemporaryDirectory(prefix="fuzz-") as tmp:
            folder = Path(tmp)
            _workspace(folder)
            argv = to_argv(payload, folder)
            shown = (folder / names).read_text(encoding="utf-8") if names else ""
            keys = payload[1] if family == "scenarios" else None
            attempt(argv, folder, tally, names=names, shown=shown, keys=keys)

    with _limits():
        run()
    return tally


@contextlib.contextmanager
def _limits():
    saved = {k: os.environ.get(k) for k in FUZZ_LIMITS}
    os.environ.update(FUZZ_LIMITS)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def warm_up() -> None:
    """Import what the commands import, so that a refusal's time is its own, not the interpreter's start."""
    import swarm_bullet.cli
    import swarm_bullet.report
    import swarm_bullet.runner
    import swarm_bullet.shapes
    import swarm_bullet.sweep  # noqa: F401


def make_parser() -> argparse.ArgumentParser:
    """The command line (tests/test_doc_commands.py parses the documented commands with it)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--examples", type=int, default=2000, help="max_examples per family (default 2000)")
    parser.add_argument("--quick", action="store_true", help="15 examples per family")
    parser.add_argument("--families", nargs="+", choices=list(_families()), help="default: all three")
    parser.add_argument("--skip-shapes-attacks", action="store_true",
                        help="skip inputs holding the text: characters the shapes package must refuse")
    return parser


def main() -> int:
    parser = make_parser()
    args = parser.parse_args()
    examples = 15 if args.quick else args.examples
    result = {"max_examples": examples}
    warm_up()
    t0 = time.perf_counter()
    for family in args.families or list(_families()):
        tally = fuzz(family, examples, Tally(), skip_shapes_attacks=args.skip_shapes_attacks)
        times = sorted(tally.refusal_times) or [0.0]
        median = times[len(times) // 2]
        print(f"{family}: {tally.tried} inputs ({tally.skipped} skipped), {tally.held} held ({tally.worked} worked, "
              f"{tally.held - tally.worked} refused), {len(tally.broken)} broken; refusal time median "
              f"{median * 1000:.1f} ms, slowest {tally.slowest_refusal_s:.3f} s (CPU {tally.slowest_refusal_cpu_s:.3f} s); "
              f"peak refusal memory "
              f"{tally.peak_refusal_bytes / 2 ** 20:.1f} MB", flush=True)
        for argv, problem, shown in tally.broken[:5]:
            print(f"  broken: {argv!r:.200}: {problem}" + (f"\n    {shown[:600]!r}" if shown else ""), flush=True)
        result[family] = {"tried": tally.tried, "skipped": tally.skipped, "held": tally.held, "worked": tally.worked,
                          "broken": len(tally.broken), "median_refusal_s": round(median, 4),
                          "slowest_refusal_s": round(tally.slowest_refusal_s, 4),
                          "slowest_refusal_cpu_s": round(tally.slowest_refusal_cpu_s, 4),
                          "peak_refusal_mb": round(tally.peak_refusal_bytes / 2 ** 20, 2)}
    result["wall_s"] = round(time.perf_counter() - t0, 1)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    from pool import run_main
    run_main(main)

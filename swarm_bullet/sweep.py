"""Statistical sweeps: a base scenario over a grid of any of its keys, run in parallel.

A sweep file (TOML):

    base = "fig5_dna.toml"        # a scenario file, relative to this file, or a shipped scenario's name
    [grid]
    controller = ["meanshift", "task-swap", "mse", "hungarian"]
    shape = ["star", "dna"]       # the first stage's shape
    n = [50, 125, 200]            # swarm.n
    seeds = 20                    # seeds 0..19, or an explicit list [3, 7]
    world = ["kinematic", "bullet"]
    "params.rho_0" = [0.4, 0.5]   # any scenario key: top-level, or "section.key" (params, faults,
    "bullet.physics_hz" = [100, 200]   # bullet, swarm; "stages.KEY" is the first stage's)

Every trial is the base scenario with one value of each axis set. A trial whose controller is not
the base's starts from that controller's defaults (the base's [params] are the base controller's).
The whole grid is validated before any trial runs: each trial's scenario is built and checked, and
each (shape, n, spacing) is made once; a bad axis exits 2 naming `grid.KEY` and its value.

Results go to DIR/trials.csv, one row per finished trial, appended as each finishes; its columns are
controller, shape, n, seed, every other axis (a string as it is, other values as JSON), then
the figures. The M1 curve of
each trial goes to DIR/series/<trial id>.csv. A rerun with the same DIR skips the trials already in
trials.csv, so a sweep killed half-way loses nothing and repeats nothing; a trials.csv with other
columns is refused, never modified. A trial that fails is a row with its error, not a dead sweep.
Trials run on a local process pool, or on a Dask distributed cluster when a scheduler address is
given (checked, and connected within SCHEDULER_TIMEOUT_S, before any file is written).
"""

from __future__ import annotations

import copy
import csv
import hashlib
import json
import os
import string
import sys
import traceback
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from .budgets import check_budget
from .errors import InputError
from .outputs import MARKER, check_out_dir, mark, replace_dir
from .scenario import (
    Scenario,
    ScenarioFile,
    load_scenario,
    parse_scenario,
    read_toml,
    resolve_scenario_path,
)
from .validation import check_keys

KEYS = ("controller", "shape", "n", "seed")
FIGURES = ("converged", "convergence_time_s", "final_m1", "min_pair_distance_m", "robot_contacts",
           "lower_bound_s", "m2_over_bound", "sim_time_s", "wall_time_s", "stages", "all_converged", "error")
COLUMNS = KEYS + FIGURES           # a sweep with no other axis
_SAFE = set(string.ascii_letters + string.digits + "-_.")

SCHEDULER_TIMEOUT_S = 10.0       # s to connect to a Dask scheduler (env SWARM_BULLET_SCHEDULER_TIMEOUT)
_ALIASES = {"shape": ("stages", "shape"), "n": ("swarm", "n"), "start": ("swarm", "start"),
            "margin": ("swarm", "margin")}
_SECTIONS = ("params", "faults", "bullet", "swarm", "stages")
_NOT_AXES = {"name", "seed", "swarm", "stages", "params", "bullet", "faults"}   # seeds, or SECTION.KEY
_PLAIN = tuple(sorted((set(ScenarioFile.__dataclass_fields__) - _NOT_AXES) | set(_ALIASES)))


@dataclass(frozen=True)
class Sweep:
    base: Scenario
    base_path: str
    axes: tuple[str, ...]                    # KEYS first, then the other axes in file order
    values: tuple[tuple[Any, ...], ...]      # per axis, its values
    scenarios: dict[tuple, Scenario]         # trial key -> its scenario (validated)
    source: str

    def trials(self) -> list[tuple]:
        """Trial keys (their trials.csv cells: controller, shape, n, seed, other axes), in grid order."""
        return list(self.scenarios)


def _flatten(grid: dict, prefix: str = "") -> dict[str, Any]:
    """{"params": {"rho_0": [..]}} (TOML's dotted keys) -> {"params.rho_0": [..]}."""
    flat: dict[str, Any] = {}
    for key, value in grid.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def _axis_path(src: str, axis: str) -> tuple[str, ...]:
    """Where an axis sits in a scenario table: ("dt",), ("swarm", "n"), ("params", "rho_0"), ..."""
    if axis in _ALIASES:
        return _ALIASES[axis]
    if "." not in axis:
        check_keys("grid.", {axis: None}, set(_PLAIN) | {"seeds"} | {f"{s}.KEY" for s in _SECTIONS}, src)
        return (axis,)
    section, key = axis.split(".", 1)
    check_keys("grid.", {f"{section}.KEY": None}, {f"{s}.KEY" for s in _SECTIONS}, src)
    if not key or "." in key:
        raise InputError(f"{src}: grid key {axis!r} must be SECTION.KEY with one dot, e.g. 'params.rho_0'")
    return (section, key)


def _axis_values(src: str, axis: str, value: Any) -> tuple:
    if axis == "seeds" and isinstance(value, int) and not isinstance(value, bool):
        if value < 1:
            raise InputError(f"{src}: grid.seeds must be a count >= 1 or a list of seeds >= 0, got {value}")
        check_budget("max_trials", value, f"{src}: grid.seeds")
        return tuple(range(value))
    values = value if isinstance(value, list) else [value]
    if not values:
        raise InputError(f"{src}: grid.{axis} is empty; give at least one value")
    seen: set[str] = set()
    for v in values:
        if axis == "seeds" and (isinstance(v, bool) or not isinstance(v, int) or v < 0):
            raise InputError(f"{src}: grid.seeds must hold integers >= 0, got {v!r}")
        text = _cell_text(v)
        if text in seen:
            raise InputError(f"{src}: grid.{axis} holds {v!r} twice; each value once")
        seen.add(text)
    return tuple(values)


def _set(table: dict, path: tuple[str, ...], value: Any) -> None:
    if path[0] == "stages":
        if path[1:] and table.get("stages") and isinstance(table["stages"], list) and isinstance(table["stages"][0], dict):
            table["stages"][0][path[1]] = value
        return                                  # a base without a first stage fails its own validation
    if len(path) == 1:
        table[path[0]] = value
        return
    section = table.setdefault(path[0], {})
    if isinstance(section, dict):
        section[path[1]] = value


def _trial_table(base_data: dict, axes: tuple[str, ...], paths: dict, combo: tuple) -> dict:
    table = copy.deepcopy(base_data)
    values = dict(zip(axes, combo))
    controller = values.get("controller", base_data.get("controller", "meanshift"))
    if controller != base_data.get("controller", "meanshift"):
        from .controllers import CONTROLLERS

        table.pop("params", None)                           # the base's [params] are its controller's
        if controller in CONTROLLERS and table.get("preset", "paper-sim") not in CONTROLLERS[controller].presets:
            table["preset"] = "paper-sim"
    for axis, value in values.items():
        if axis == "seeds":
            table["seed"] = value
        elif axis != "controller":
            _set(table, paths[axis], value)
    table["controller"] = controller
    return table


def _key(scenario: Scenario, extra: tuple[str, ...], combo: dict) -> tuple[str, ...]:
    """A trial's key: its trials.csv cells (controller, shape, n, seed, then the other axes)."""
    return (scenario.controller, scenario.stages[0].shape, str(scenario.n), str(scenario.seed),
            *(_cell_text(combo[a]) for a in extra))


def _cell_text(value: Any) -> str:
    """An axis value as its trials.csv cell: a string as it is, anything else as JSON."""
    return value if isinstance(value, str) else json.dumps(value, sort_keys=True)


def trial_id(key: tuple) -> str:
    """A file name for a trial: its values joined by "__", with a hash of the key appended when a value
    had to be changed to be safe (text:A B and text:A_B both read text_A_B) or the name is long."""
    parts = [str(key[0]), str(key[1]), f"n{key[2]}", f"s{key[3]}", *map(str, key[4:])]
    safe = ["".join(ch if ch in _SAFE else "_" for ch in part) for part in parts]
    name = "__".join(safe)
    if safe != parts or any("__" in part or not part for part in parts) or len(name) > 120:
        digest = hashlib.sha256(json.dumps([str(k) for k in key]).encode()).hexdigest()[:12]
        name = f"{name[:100]}__{digest}"
    return name


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file; every trial's scenario is checked before any work starts."""
    import itertools

    src = str(path)
    resolved, data = read_toml(path)
    if ("swarm" in data or "stages" in data) and "grid" not in data:
        raise InputError(f"{src}: this is a scenario file, not a sweep; run it with `swarm-bullet run {src} --out DIR`, "
                         f"or sweep it from a file with base = {resolved.name!r} and a [grid] table")
    check_keys("", data, {"base", "grid"}, src)
    if "base" not in data and isinstance(data.get("grid"), dict) and "base" in data["grid"]:
        raise InputError(f"{src}: grid.base: base comes after the [grid] header, so TOML puts it in that table; "
                         "move `base = ...` above [grid]")
    if "base" not in data or not isinstance(data["base"], str):
        raise InputError(f"{src}: base must name a scenario file (relative to the sweep file) or a shipped scenario")
    base_ref = resolved.parent / data["base"]
    try:
        base_path = str(base_ref if base_ref.is_file() else resolve_scenario_path(data["base"]))
    except InputError as exc:
        raise InputError(f"{src}: base: {exc}") from None
    _, base_data = read_toml(base_path)
    if "grid" in base_data:
        inner = f" (its own base is {base_data['base']!r})" if isinstance(base_data.get("base"), str) else ""
        raise InputError(f"{src}: base = {data['base']!r} is a sweep, not a scenario{inner}; a sweep's base must be "
                         "a scenario: name that scenario and put both grids' axes in this [grid]")
    base = load_scenario(base_path)
    grid = data.get("grid", {})
    if not isinstance(grid, dict):
        raise InputError(f"{src}: [grid] must be a table")
    grid = _flatten(grid)
    paths = {axis: _axis_path(src, axis) for axis in grid if axis not in ("controller", "seeds")}
    values = {axis: _axis_values(src, axis, v) for axis, v in grid.items()}
    total = 1
    for v in values.values():
        total *= len(v)
    check_budget("max_trials", total, f"{src}: [grid] (the product of its axes)")
    axes = tuple(values)
    extra = tuple(a for a in axes if a not in ("controller", "shape", "n", "seeds"))
    for axis in axes:                     # each value alone on the base: a bad one is named by its axis
        for value in values[axis]:
            _check_trial(base_data, (axis,), paths, (value,), f"{src}: grid.{axis} = {value!r}")
    # every combination of the other axes is built and checked once; the seed (checked alone above,
    # and a seed >= 0 never makes a valid scenario invalid) is then set on it
    seeds = values.pop("seeds", None)
    rest = tuple(values)
    scenarios: dict[tuple, Scenario] = {}
    for combo in itertools.product(*(values[a] for a in rest)):
        named = ", ".join(f"{a} = {v!r}" for a, v in zip(rest, combo)) or "of the base"
        scenario = _check_trial(base_data, rest, paths, combo, f"{src}: the trial {named}")
        for seed in seeds if seeds is not None else (scenario.seed,):
            trial = replace(scenario, seed=seed, name=f"{scenario.name}-{seed}")
            scenarios[_key(trial, extra, dict(zip(rest, combo)))] = trial
    if seeds is not None:
        values["seeds"] = seeds
    _check_shapes(src, scenarios.values(), "shape" in axes)
    return Sweep(base, base_path, KEYS + extra, tuple(values[a] for a in axes), scenarios, src)


def _check_trial(base_data: dict, axes: tuple, paths: dict, combo: tuple, where: str) -> Scenario:
    table = _trial_table(base_data, axes, paths, combo)
    try:
        scenario = parse_scenario(table, "<trial>")
    except InputError as exc:
        raise InputError(f"{where}: {str(exc).removeprefix('<trial>: ')}") from None
    return replace(scenario, source=where.split(": ", 1)[0], name=f"{scenario.name}-{scenario.controller}-"
                   f"{scenario.stages[0].shape}-{scenario.n}")


def _check_shapes(src: str, scenarios: Iterable[Scenario], shape_axis: bool) -> None:
    """Make each distinct (shape, targets, spacing) of the grid once, before any trial runs."""
    from .shapes import make_shape

    seen = set()
    for sc in scenarios:
        for idx, st in enumerate(sc.stages):
            job = (st.shape, st.targets or sc.n, st.spacing)
            if job in seen:
                continue
            seen.add(job)
            try:
                make_shape(*job)
            except InputError as exc:
                key = "grid.shape" if idx == 0 and shape_axis else f"stages[{idx}].shape (of the base)"
                raise InputError(f"{src}: {key} = {st.shape!r} with n = {job[1]}, spacing = "
                                 f"{st.spacing:g}: {exc}") from None


def run_trial(scenario: Scenario, key: tuple) -> tuple[dict, list[tuple[float, float]]]:
    """Run one trial; returns its trials.csv row and its M1 curve. Never raises: errors become the row."""
    row: dict[str, Any] = {"key": key}
    try:
        from .runner import run_scenario

        summary, rec = run_scenario(scenario, progress=False)
        first = summary["stages"][0]
        for name in ("converged", "convergence_time_s", "final_m1", "min_pair_distance_m", "robot_contacts",
                     "lower_bound_s", "m2_over_bound"):
            row[name] = first[name]
        row.update(sim_time_s=summary["sim_time_s"], wall_time_s=summary["wall_time_s"],
                   stages=len(summary["stages"]), all_converged=summary["converged"], error="")
        series = [(t, r["m1"]) for t, r, s in zip(rec.times, rec.rows, rec.stages) if s == 0]
        series = [(t - series[0][0], m) for t, m in series]
    except InputError as exc:            # bad input found while running (start positions): no traceback
        row["error"] = f"InputError: {exc}".replace("\n", " ")[:500]
        series = []
    except Exception as exc:  # noqa: BLE001 - a failed trial is a row, not a dead sweep
        row["error"] = f"{type(exc).__name__}: {exc}".replace("\n", " ")[:500]
        traceback.print_exc(file=sys.stderr)
        series = []
    return row, series


def _local_results(jobs: list[tuple[Scenario, tuple]], workers: int) -> Iterator[tuple[dict, list]]:
    from concurrent.futures import ProcessPoolExecutor, as_completed

    if workers <= 1:
        for scenario, key in jobs:
            yield run_trial(scenario, key)
        return
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(run_trial, scenario, key) for scenario, key in jobs]
        for fut in as_completed(futures):
            yield fut.result()


def scheduler_timeout() -> float:
    raw = os.environ.get("SWARM_BULLET_SCHEDULER_TIMEOUT")
    if raw is None:
        return SCHEDULER_TIMEOUT_S
    try:
        value = float(raw)
    except ValueError:
        value = float("nan")
    if not 0 < value < 3600:
        raise InputError(f"environment: SWARM_BULLET_SCHEDULER_TIMEOUT must be seconds in (0, 3600), got {raw!r}")
    return value


def check_scheduler(address: str) -> tuple[str, int]:
    """(host, port) of a scheduler address `tcp://HOST:PORT` (or tls://); InputError with the fix otherwise."""
    from urllib.parse import urlsplit

    text = str(address).strip()
    if text.startswith(("http://", "https://")):
        raise InputError(f"--scheduler {address!r} is a web address (a dashboard?); a Dask scheduler listens on "
                         "tcp://HOST:PORT (port 8786 by default)")
    try:
        parts = urlsplit(text if "://" in text else f"tcp://{text}")
        host, port = parts.hostname, parts.port
    except ValueError as exc:
        raise InputError(f"--scheduler {address!r}: not an address tcp://HOST:PORT ({exc})") from None
    if parts.scheme not in ("tcp", "tls") or not host or port is None or parts.path not in ("", "/") \
            or port < 1:
        raise InputError(f"--scheduler {address!r}: expected tcp://HOST:PORT (or tls://HOST:PORT), "
                         "e.g. tcp://127.0.0.1:8786")
    return host, port


def _probe_scheduler(address: str, timeout: float) -> None:
    """Connect to a scheduler and wait for its first handshake bytes, within `timeout` s."""
    import socket

    host, port = check_scheduler(address)
    try:
        with socket.create_connection((host, port), timeout=timeout) as sock:
            sock.settimeout(timeout)
            if not sock.recv(1):
                raise InputError(f"--scheduler {address}: the server closed the connection; is it a Dask scheduler?")
    except TimeoutError:
        raise InputError(f"--scheduler {address}: no answer within {timeout:g} s (is a Dask scheduler running "
                         "there? set SWARM_BULLET_SCHEDULER_TIMEOUT=S to wait longer)") from None
    except OSError as exc:
        raise InputError(f"--scheduler {address}: cannot connect ({exc.strerror or exc})") from None


def connect(scheduler: Any):
    """A Dask Client for `scheduler` (an address or a Client), connected within scheduler_timeout().

    The address is checked and probed before distributed is imported (that import alone takes seconds)."""
    if isinstance(scheduler, str):
        timeout = scheduler_timeout()
        _probe_scheduler(scheduler, timeout)
    try:
        from distributed import Client
    except ImportError:
        raise InputError("--scheduler needs the 'distributed' package: pip install 'swarm_bullet[dask]'") from None
    if isinstance(scheduler, Client):
        return scheduler
    try:
        return Client(scheduler, timeout=f"{timeout}s")
    except (OSError, TimeoutError) as exc:
        raise InputError(f"--scheduler {scheduler}: cannot connect within {timeout:g} s ({exc})") from None


def _dask_results(jobs: list[tuple[Scenario, tuple]], client) -> Iterator[tuple[dict, list]]:
    from distributed import as_completed

    futures = [client.submit(run_trial, scenario, key, pure=False) for scenario, key in jobs]
    for fut in as_completed(futures):
        yield fut.result()


def _prepare(out: Path, sweep: Sweep, force: bool) -> set[tuple]:
    """Check DIR and its trials.csv (ours, with this sweep's columns) and return the finished keys."""
    replace = check_out_dir(out, force, resumable="trials.csv")
    columns = list(sweep.axes) + list(FIGURES)
    path = out / "trials.csv"
    if not replace and path.is_file():
        header, rows = read_table(path, allow_empty=True)
        if header is not None and header != columns:
            raise InputError(f"{path}: its columns are {','.join(header)[:200]}, not this sweep's "
                             f"{','.join(columns)}; give another --out (or --force to start afresh)")
        return {r["key"] for r in rows}
    return set()


def run_sweep(sweep: Sweep, out_dir: str | Path, *, workers: int | None = None, scheduler: Any = None,
              progress: bool | None = None, force: bool = False) -> Path:
    """Run every trial not yet in out_dir/trials.csv; returns the path of trials.csv."""
    out = Path(out_dir)
    done = _prepare(out, sweep, force)
    client = connect(scheduler) if scheduler is not None else None
    try:
        return _run(sweep, out, done, workers, client, progress, force)
    finally:
        if client is not None and client is not scheduler:
            client.close()


def _run(sweep: Sweep, out: Path, done: set, workers, client, progress, force: bool) -> Path:
    import tempfile

    if force and out.is_dir() and any(out.iterdir()):       # --force: start afresh in a new folder
        fresh = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=out.parent))
        mark(fresh)
        replace_dir(out, fresh)
        done = set()
    out.mkdir(parents=True, exist_ok=True)
    if not (out / MARKER).is_file():
        mark(out)
    (out / "series").mkdir(exist_ok=True)
    todo = [(sc, key) for key, sc in sweep.scenarios.items() if key not in done]
    path = out / "trials.csv"
    new_file = not path.is_file() or path.stat().st_size == 0
    if progress is None:
        progress = sys.stderr.isatty()
    from tqdm import tqdm

    total = len(sweep.scenarios)
    bar = tqdm(total=total, initial=total - len(todo), desc="trials", unit="trial", disable=not progress)
    results: Iterable = (_dask_results(todo, client) if client is not None
                         else _local_results(todo, workers or (os.cpu_count() or 1)))
    with open(path, "a", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        if new_file:
            writer.writerow(list(sweep.axes) + list(FIGURES))
            fh.flush()
        for row, series in results:
            key = row.pop("key")
            series_path = out / "series" / f"{trial_id(key)}.csv"
            tmp = series_path.with_suffix(".tmp")
            with open(tmp, "w", encoding="utf-8") as sf:
                sf.write("t,m1\n" + "".join(f"{t:.3f},{m:.6f}\n" for t, m in series))
            os.replace(tmp, series_path)
            writer.writerow(list(key) + [row.get(name, "") for name in FIGURES])   # the row last: it marks the trial done
            fh.flush()
            os.fsync(fh.fileno())
            bar.update(1)
    bar.close()
    return path


def _cell(path: Path, line: int, column: str, text: str) -> Any:
    """One trials.csv cell, parsed as its column says; InputError naming the line and column."""
    def bad(expected: str) -> InputError:
        return InputError(f"{path} line {line}: column {column} must be {expected}, got {text[:60]!r}")

    if column in ("controller", "shape", "error"):
        return text
    if column in ("n", "seed"):
        if not text.isdigit():
            raise bad("a whole number >= 0")
        return int(text)
    if column not in FIGURES:                       # another grid axis: JSON, or a string as it is
        try:
            return json.loads(text)
        except ValueError:
            return text
    if text in ("", "None"):
        return None
    if text in ("True", "False"):
        return text == "True"
    try:
        return float(text)          # inf is a figure too: the min pair distance of a one-robot swarm
    except ValueError:
        raise bad("a number, True, False or empty") from None


def _line_of(raw: bytes, offset: int) -> int:
    return raw.count(b"\n", 0, offset) + 1


def _decoded(path: Path) -> str:
    check_budget("max_trials_csv_bytes", path.stat().st_size, f"{path}: the file")
    raw = path.read_bytes()
    nul = raw.find(b"\0")
    if nul >= 0:
        raise InputError(f"{path} line {_line_of(raw, nul)}: holds a NUL byte; "
                         "not a trials.csv written by swarm-bullet")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path} line {_line_of(raw, exc.start)}: not UTF-8 text") from None


def read_table(path: Path, *, allow_empty: bool = False) -> tuple[list[str] | None, list[dict]]:
    """(header, rows) of a trials.csv, every cell checked; each row also gets its "key" (the raw axis
    cells), "trial" (its id) and "variant" (controller plus the other axes, for the report)."""
    import io

    text = _decoded(path)
    try:
        lines = list(csv.reader(io.StringIO(text, newline="")))
    except csv.Error as exc:
        raise InputError(f"{path}: not a CSV file ({exc})") from None
    if not lines:
        if allow_empty:
            return None, []
        raise InputError(f"{path}: empty; no header row")
    if not text.endswith("\n"):
        raise InputError(f"{path} line {len(lines)}: the last row has no line end (a truncated file?)")
    header = lines[0]
    extra = header[len(KEYS): len(header) - len(FIGURES)]
    if tuple(header[: len(KEYS)]) != KEYS or tuple(header[len(header) - len(FIGURES):]) != FIGURES \
            or len(header) < len(COLUMNS) or len(set(header)) != len(header):
        raise InputError(f"{path} line 1: not a trials.csv written by swarm-bullet sweep (its header is "
                         f"{','.join(header)[:120]!r}; expected {','.join(KEYS)},[other axes,]{','.join(FIGURES)})")
    check_budget("max_trials", len(lines) - 1, f"{path}: its rows")
    rows = []
    for line, cells in enumerate(lines[1:], start=2):
        if len(cells) != len(header):
            raise InputError(f"{path} line {line}: {len(cells)} cells, expected {len(header)} (a truncated or "
                             "edited row?)")
        row = {col: _cell(path, line, col, cell) for col, cell in zip(header, cells)}
        row["key"] = tuple(cells[: len(header) - len(FIGURES)])
        row["trial"] = trial_id(row["key"])
        row["variant"] = " ".join([row["controller"], *(f"{a}={cells[len(KEYS) + i]}" for i, a in enumerate(extra))])
        rows.append(row)
    return header, rows


def read_trials(out_dir: str | Path) -> list[dict]:
    """trials.csv as dicts with numbers parsed (None for empty cells); InputError with the line if it is bad."""
    path = Path(out_dir) / "trials.csv"
    if not path.is_file():
        raise InputError(f"{out_dir}: no trials.csv here; run `swarm-bullet sweep SWEEP.toml --out {out_dir}` first")
    return read_table(path)[1]


def sweep_status(sweep: Sweep, out_dir: str | Path) -> tuple[int, str]:
    """(exit status, one-line summary) of a finished sweep: 0 unless every trial of the grid failed."""
    rows = [r for r in read_trials(out_dir) if r["key"] in sweep.scenarios]
    failed = [r for r in rows if r["error"]]
    message = f"{len(rows)}/{len(sweep.scenarios)} trials" + (
        f" ({len(failed)} failed: see the error column)" if failed else "")
    if rows and len(failed) == len(rows):
        first = failed[0]["error"]
        if all(r["error"].startswith("InputError") for r in failed):
            raise InputError(f"{sweep.source}: every trial failed ({len(failed)}); the first: {first}")
        print(f"error: every trial failed ({len(failed)}); the first: {first}", file=sys.stderr)
        return 1, message
    return 0, message

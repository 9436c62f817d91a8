"""Hostile input: generated scenarios, sweep grids and argument lists (Hypothesis), and a table of
attack families, all through `cli.main`. The promise: the command works, or it exits 2 with one
`error:` line naming the file (and key), no traceback, nothing written, within 2 s and 200 MB.

The generated inputs come from benchmarks/fuzz_inputs.py, which runs thousands of them; here each
family runs CI_EXAMPLES of them, derandomized (the same inputs on every run).
"""

from __future__ import annotations

import importlib.util
import sys
import time
import tracemalloc
from pathlib import Path

import pytest

from swarm_bullet import cli
from swarm_bullet.sweep import COLUMNS

CI_EXAMPLES = 10          # per family; the benchmark's default is 2000

_spec = importlib.util.spec_from_file_location("fuzz_inputs", Path(__file__).parents[1] / "benchmarks" / "fuzz_inputs.py")
fuzz_inputs = sys.modules.setdefault("fuzz_inputs", importlib.util.module_from_spec(_spec))
_spec.loader.exec_module(fuzz_inputs)


@pytest.mark.parametrize("family", ["scenarios", "grids", "arguments"])
def test_generated_inputs_keep_the_promise(family):
    tally = fuzz_inputs.fuzz(family, CI_EXAMPLES, fuzz_inputs.Tally(), derandomize=True, skip_shapes_attacks=True)
    assert tally.tried >= CI_EXAMPLES // 2
    assert tally.broken == []
    assert tally.slowest_refusal_s < fuzz_inputs.REFUSAL_SECONDS
    assert tally.peak_refusal_bytes < fuzz_inputs.REFUSAL_BYTES


BASE = 'name = "h"\nseed = 2\n{top}[swarm]\nn = {n}\n[[stages]]\nshape = "{shape}"\ntimeout = 20\n{stage}{tables}'


def scenario(top="", n=8, shape="star", stage="", tables=""):
    return BASE.format(top=top, n=n, shape=shape, stage=stage, tables=tables)


ROW = "meanshift,star,10,0,True,3.6,0.99,0.4,,1.9,1.8,3.6,0.07,1,True,\n"
TRIALS = ",".join(COLUMNS) + "\n" + ROW

# (family, case, files to write {name: text or bytes}, argv, fragment of the one error line)
ATTACKS = [
    ("limits", "n of 1e8", {"s.toml": scenario(n=100_000_000)}, None, "max_robots"),
    ("limits", "targets of 1e8", {"s.toml": scenario(stage="targets = 100000000\n")}, None, "max_targets"),
    ("limits", "export --n 1e9", {}, ["shapes", "export", "star", "--n", "1000000000", "--out", "o.csv"], "max_targets"),
    ("limits", "show --n 2**62", {}, ["shapes", "show", "star", "--n", str(2 ** 62), "--out", "o.png"], "max_targets"),
    ("limits", "dt of 1e-9", {"s.toml": scenario(top="dt = 1e-9\n")}, None, "max_steps_per_stage"),
    ("limits", "physics_hz of 1e9", {"s.toml": scenario(tables="[bullet]\nphysics_hz = 1e9\n")}, None,
     "bullet.physics_hz must be"),
    ("limits", "physics steps per period", {"s.toml": scenario(top='dt = 20\nworld = "bullet"\n',
                                                                  tables="[bullet]\nphysics_hz = 1000\n")},
     None, "max_physics_steps_per_period"),
    ("limits", "1000 stages", {"s.toml": scenario() + '[[stages]]\nshape = "star"\n' * 999}, None, "max_stages"),
    ("limits", "a name of 5000 characters", {"s.toml": scenario(top=f'name = "{"n" * 5000}"\n').replace('name = "h"\n', "")},
     None, "max_name_length"),
    ("limits", "a 20 MB scenario file", {"s.toml": "# " + "x" * 20_000_000 + "\n" + scenario()}, None, "max_toml_bytes"),
    ("limits", "a 1 MB string", {"s.toml": scenario(top=f'name = "{"n" * 1_000_000}"\n').replace('name = "h"\n', "")},
     None, "max_toml_bytes"),
    ("limits", "every step recorded", {"s.toml": scenario(n=40000, top="record_every = 0.001\ndt = 0.001\n",
                                                          stage="timeout = 1000\n").replace("timeout = 20\n", "")},
     None, "max_recorded_values"),
    ("limits", "TOML nested 10000 deep", {"s.toml": "x = " + "[" * 10_000 + "]" * 10_000 + "\n"}, None, "s.toml"),
    ("types", "seed -5 in the file", {"s.toml": scenario().replace("seed = 2", "seed = -5")}, None, "seed must be >= 0"),
    ("types", "--seed -5", {"s.toml": scenario()}, ["run", "s.toml", "--out", "o", "--seed", "-5"], "--seed"),
    ("types", "--seed 1.5", {"s.toml": scenario()}, ["run", "s.toml", "--out", "o", "--seed", "1.5"], "--seed"),
    ("types", "r_s a list", {"s.toml": scenario(tables="[params]\nr_s = [1.8, 2]\n")}, None, "params.r_s must be a number"),
    ("types", "r_s a table", {"s.toml": scenario(tables="[params.r_s]\nx = 1\n")}, None, "params.r_s must be a number"),
    ("types", "capture_fraction text", {"s.toml": scenario(tables='[params]\ncapture_fraction = "lots"\n')}, None,
     "params.capture_fraction must be a number"),
    ("types", "shift_angle inf", {"s.toml": scenario(tables="[params]\nshift_angle = inf\n")}, None,
     "params.shift_angle must be a finite number"),
    ("types", "self_in_neighbourhood 1", {"s.toml": scenario(tables="[params]\nself_in_neighbourhood = 1\n")}, None,
     "params.self_in_neighbourhood must be true or false"),
    ("types", "v_max true", {"s.toml": scenario(tables="[params]\nv_max = true\n")}, None, "not true/false"),
    ("types", "physics_hz text", {"s.toml": scenario(tables='[bullet]\nphysics_hz = "quick"\n')}, None,
     "bullet.physics_hz must be a number"),
    ("types", "k_omega zero", {"s.toml": scenario(tables="[bullet]\nk_omega = 0\n")}, None, "bullet.k_omega must be > 0"),
    ("types", "k_omega text", {"s.toml": scenario(tables='[bullet]\nk_omega = "fast"\n')}, None, "bullet.k_omega must be"),
    ("types", "gui 'false'", {"s.toml": scenario(tables='[bullet]\ngui = "false"\n')}, None, "bullet.gui must be true or false"),
    ("types", "dt above the timeout", {"s.toml": scenario(top="dt = 25\n")}, None, "must not exceed stages[0].timeout"),
    ("types", "n a string", {"s.toml": scenario(n='"eight"')}, None, "swarm.n must be a whole number"),
    ("types", "stages a table", {"s.toml": 'seed = 1\nstages = {shape = "star"}\n[swarm]\nn = 4\n'}, None,
     "write each stage under [[stages]]"),
    ("types", "a key with a NUL", {"s.toml": scenario(top='"we\\u0000ird" = 1\n')}, None, "unknown key"),
    ("output", "run into a non-empty folder", {"s.toml": scenario(), "o/notes.txt": "mine"}, ["run", "s.toml", "--out", "o"],
     "--force"),
    ("output", "--force on a folder of someone else's", {"s.toml": scenario(), "o/notes.txt": "mine"},
     ["run", "s.toml", "--out", "o", "--force"], "did not write"),
    ("output", "run --out a file", {"s.toml": scenario(), "f": "x"}, ["run", "s.toml", "--out", "f"], "is a file"),
    ("output", "run --out ''", {"s.toml": scenario()}, ["run", "s.toml", "--out", ""], "--out must name"),
    ("output", "show .PNG?", {}, ["shapes", "show", "star", "--n", "9", "--out", "s.png?"], "is not one matplotlib writes"),
    ("output", "show into a folder", {"d/x": ""}, ["shapes", "show", "star", "--n", "9", "--out", "d"], "is a folder"),
    ("output", "export over a file", {"t.csv": "keep"}, ["shapes", "export", "star", "--n", "9", "--out", "t.csv"],
     "--force to overwrite"),
    ("report", "truncated trials.csv", {"r/trials.csv": TRIALS[:-9]}, ["report", "r"], "no line end"),
    ("report", "garbage trials.csv", {"r/trials.csv": "\x01\x02garbage\n"}, ["report", "r"], "line 1: not a trials.csv"),
    ("report", "NUL in trials.csv", {"r/trials.csv": TRIALS.replace("star", "st\0ar")}, ["report", "r"], "line 2: holds a NUL"),
    ("report", "Latin-1 trials.csv", {"r/trials.csv": TRIALS.replace("star", "st\xe9r").encode("latin-1")}, ["report", "r"],
     "line 2: not UTF-8"),
    ("report", "foreign header", {"r/trials.csv": "a,b\n1,2\n"}, ["report", "r"], "not a trials.csv"),
    ("report", "a number that is text", {"r/trials.csv": TRIALS.replace(",3.6,", ",soon,", 1)}, ["report", "r"],
     "line 2: column convergence_time_s"),
    ("report", "a corrupt series file", {"r/trials.csv": TRIALS, "r/series/meanshift__star__n10__s0.csv": "t,m1\n1,2,3\n"},
     ["report", "r"], "line 2: expected two numbers"),
    ("sweeps", "scheduler garbage", {"g.toml": 'base = "small_star"\n'}, ["sweep", "g.toml", "--out", "o", "--scheduler",
                                                                        "::::"], "--scheduler"),
    ("sweeps", "scheduler http", {"g.toml": 'base = "small_star"\n'}, ["sweep", "g.toml", "--out", "o", "--scheduler",
                                                                     "https://dash:8787/status"], "web address"),
    ("sweeps", "scheduler refused", {"g.toml": 'base = "small_star"\n'}, ["sweep", "g.toml", "--out", "o", "--scheduler",
                                                                        "tcp://127.0.0.1:9"], "cannot connect"),
    ("sweeps", "negative seeds", {"g.toml": 'base = "small_star"\n[grid]\nseeds = [0, -2]\n'}, ["sweep", "g.toml", "--out", "o"],
     "grid.seeds must hold integers >= 0"),
    ("sweeps", "duplicate shapes", {"g.toml": 'base = "small_star"\n[grid]\nshape = ["star", "star"]\n'},
     ["sweep", "g.toml", "--out", "o"], "grid.shape holds 'star' twice"),
    ("sweeps", "n above a CSV's points", {"g.toml": 'base = "small_star"\n[grid]\nshape = ["p.csv"]\nn = [3]\n',
                                           "p.csv": "x,y\n0,0\n1,0\n"}, ["sweep", "g.toml", "--out", "o"], "grid.shape = 'p.csv'"),
    ("sweeps", "a foreign trials.csv", {"g.toml": 'base = "small_star"\n', "o/trials.csv": "name,score\n"},
     ["sweep", "g.toml", "--out", "o"], "not a trials.csv"),
    ("sweeps", "an ill-typed axis", {"g.toml": 'base = "small_star"\n[grid]\n"bullet.gui" = ["no"]\n'},
     ["sweep", "g.toml", "--out", "o"], "grid.bullet.gui = 'no': bullet.gui must be true or false"),
    ("sweeps", "an unknown dotted axis", {"g.toml": 'base = "small_star"\n[grid]\n"faults.mesage_loss" = [0.1]\n'},
     ["sweep", "g.toml", "--out", "o"], "did you mean 'message_loss'"),
    ("sweeps", "too many trials", {"g.toml": 'base = "small_star"\n[grid]\nseeds = 100000\nn = [10, 20]\n'},
     ["sweep", "g.toml", "--out", "o"], "max_trials"),
]
SHAPES_OWN = [   # text: shapes are the shapes package's to refuse; kept here so the CLI's promise is watched
    ("text", "a zero-width space", {"s.toml": scenario(shape="text:\u200b")}, None, "s.toml"),
    ("text", "a right-to-left override", {"s.toml": scenario(shape="text:A\u202eB")}, None, "s.toml"),
]
FAULTS_OWN = [   # the [faults] bounds are swarm_bullet.faults' (found by benchmarks/fuzz_inputs.py)
    ("faults", "localisation noise of 1e200 m", {"s.toml": scenario(tables="[faults]\nlocalisation_noise = 1e200\n")},
     None, "faults.localisation_noise"),
    ("faults", "actuator noise of 1e161", {"s.toml": scenario(top='controller = "hungarian"\n',
                                                                tables="[faults]\nactuator_noise = 1e161\n")},
     None, "faults.actuator_noise"),
]


def _write(folder: Path, files: dict) -> None:
    for name, content in files.items():
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(content if isinstance(content, bytes) else content.encode("utf-8"))


def _listing(folder: Path) -> list:
    return sorted((str(p.relative_to(folder)), p.stat().st_size if p.is_file() else -1) for p in folder.rglob("*"))


def _attack(tmp_path, monkeypatch, capsys, files, argv, fragment):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("SWARM_BULLET_SCHEDULER_TIMEOUT", "1")
    _write(tmp_path, files)
    argv = argv or ["run", "s.toml", "--out", "o"]
    before = _listing(tmp_path)
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        status = cli.main(argv)
    finally:
        seconds = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    err = capsys.readouterr().err
    assert status == 2, err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert fragment in err, err
    assert _listing(tmp_path) == before                     # nothing written, nothing changed
    assert seconds < 2.0 and peak < 200 * 2 ** 20, (seconds, peak)


@pytest.mark.parametrize("family, case, files, argv, fragment", ATTACKS + SHAPES_OWN + FAULTS_OWN,
                         ids=[f"{a[0]}: {a[1]}" for a in ATTACKS + SHAPES_OWN + FAULTS_OWN])
def test_attack(tmp_path, monkeypatch, capsys, family, case, files, argv, fragment):
    _attack(tmp_path, monkeypatch, capsys, files, argv, fragment)

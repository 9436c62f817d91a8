"""Every user-facing entry rejects bad input the same way: one `error: ...` line on stderr that names
the file and key and what is expected, exit status 2, no traceback, and no output left behind.

The tables run in-process through `cli.main(argv)`; two real subprocesses check the same promise
end to end (the module entry point, and an argparse mistake)."""

import os
import subprocess
import sys

import pytest

from swarm_bullet import cli

GOOD = """name = "ok"
seed = 1
world = "kinematic"
[swarm]
n = 10
[[stages]]
shape = "star"
spacing = 1.0
timeout = 30
"""


def _edit(old, new):
    assert old in GOOD
    return GOOD.replace(old, new)


# (case id, scenario text, expected message fragment)
SCENARIO_CASES = [
    ("misspelt top key", _edit('world = "kinematic"', 'wrold = "kinematic"'), "unknown key 'wrold'; did you mean 'world'?"),
    ("misspelt stage key", _edit("timeout = 30", "timout = 30"), "did you mean 'timeout'?"),
    ("unknown section", GOOD + "[swam]\nn = 3\n", "unknown key 'swam'; did you mean 'swarm'?"),
    ("wrong type", _edit("seed = 1", 'seed = "one"'), "seed must be a whole number"),
    ("negative seed", _edit("seed = 1", "seed = -1"), "seed must be >= 0, got -1"),
    ("bool seed", _edit("seed = 1", "seed = true"), "seed must be a number, not true/false"),
    ("negative n", _edit("n = 10", "n = -3"), "swarm.n must be >= 1, got -3"),
    ("zero n", _edit("n = 10", "n = 0"), "swarm.n must be >= 1, got 0"),
    ("float n", _edit("n = 10", "n = 10.0"), "swarm.n must be a whole number"),
    ("huge n", _edit("n = 10", "n = 10000000"), "above the limit of 50000 (max_robots)"),
    ("huge targets", _edit("timeout = 30", "timeout = 30\ntargets = 100000000"), "max_targets"),
    ("zero dt", _edit('world = "kinematic"', 'world = "kinematic"\ndt = 0'), "dt must be > 0, got 0"),
    ("tiny dt", _edit('world = "kinematic"', 'world = "kinematic"\ndt = 1e-9'), "max_steps_per_stage"),
    ("dt above the timeout", _edit('world = "kinematic"', 'world = "kinematic"\ndt = 60'), "must not exceed stages[0].timeout"),
    ("nan dt", _edit('world = "kinematic"', 'world = "kinematic"\ndt = nan'), "dt must be a finite number"),
    ("negative spacing", _edit("spacing = 1.0", "spacing = -1"), "stages[0].spacing must be > 0, got -1"),
    ("too many stages", GOOD + '[[stages]]\nshape = "star"\n' * 120, "max_stages"),
    ("long name", _edit('name = "ok"', f'name = "{"x" * 5000}"'), "max_name_length"),
    ("negative v_max", GOOD + "[params]\nv_max = -2.0\n", "params.v_max must be > 0"),
    ("zero r_s", GOOD + "[params]\nr_s = 0.0\n", "params.r_s must be > 0"),
    ("r_s a list", GOOD + "[params]\nr_s = [1, 2]\n", "params.r_s must be a number"),
    ("capture_fraction a string", GOOD + '[params]\ncapture_fraction = "x"\n', "params.capture_fraction must be a number"),
    ("shift_angle nan", GOOD + "[params]\nshift_angle = nan\n", "params.shift_angle must be a finite number"),
    ("bool param as string", GOOD + '[params]\nself_in_neighbourhood = "yes"\n', "params.self_in_neighbourhood must be true or false"),
    ("r_s too small for spacing", GOOD + "[params]\nr_s = 1.2\n", "r_s = 1.2 m is too small for stages[0].spacing"),
    ("unknown param", GOOD + "[params]\nrho0 = 0.5\n", "unknown key 'params.rho0'; did you mean 'rho_0'?"),
    ("params not a table", _edit('seed = 1', 'seed = 1\nparams = 3'), "[params] must be a table"),
    ("unknown shape", _edit('shape = "star"', 'shape = "starr"'), "bad.toml: stages[0].shape = 'starr': "),
    ("unknown controller", _edit('world = "kinematic"', 'world = "kinematic"\ncontroller = "magic"'), "controller must be one of"),
    ("preset of another controller", _edit('world = "kinematic"', 'world = "kinematic"\npreset = "nope"'), "preset must be one of"),
    ("unknown world", _edit('world = "kinematic"', 'world = "mujoco"'), "world must be one of"),
    ("unknown robot", _edit('world = "kinematic"', 'world = "kinematic"\nrobot = "roomba"'), "robot must be one of"),
    ("targets fewer than n", _edit("timeout = 30", "timeout = 30\ntargets = 5"), "targets must be >= swarm.n"),
    ("bad fault", GOOD + "[faults]\nmessage_loss = 2.0\n", "faults.message_loss is a probability"),
    ("loss without broadcasts", _edit('world = "kinematic"', 'world = "kinematic"\ncontroller = "hungarian"')
     + "[faults]\nmessage_loss = 0.1\n", "needs a controller that broadcasts"),
    ("bullet physics_hz a string", GOOD + '[bullet]\nphysics_hz = "fast"\n', "bullet.physics_hz must be a number"),
    ("bullet physics_hz huge", GOOD + "[bullet]\nphysics_hz = 1e9\n", "bullet.physics_hz must be"),
    ("bullet k_omega negative", GOOD + "[bullet]\nk_omega = -1\n", "bullet.k_omega must be > 0"),
    ("bullet gui a string", GOOD + '[bullet]\ngui = "no"\n', "bullet.gui must be true or false"),
    ("bullet dt not whole steps", _edit("world = \"kinematic\"", "world = \"bullet\"") + "[bullet]\nphysics_hz = 33\n",
     "whole number of physics steps"),
    ("bullet unknown option", GOOD + "[bullet]\nphysic_hz = 100\n", "did you mean 'physics_hz'"),
    ("bullet robots_per_client negative", GOOD + "[bullet]\nrobots_per_client = -1\n", "bullet.robots_per_client must be >= 0"),
    ("bullet handover_margin negative", GOOD + "[bullet]\nhandover_margin = -0.5\n", "bullet.handover_margin must be >= 0"),
    ("not TOML", "name = \n", "not valid TOML"),
    ("nested too deep", "a = " + "[" * 3000 + "]" * 3000 + "\n", "bad.toml"),
    ("not UTF-8", None, "not UTF-8"),
    ("no stages", GOOD.split("[[stages]]")[0], "at least one [[stages]]"),
    ("no swarm", GOOD.replace("[swarm]\nn = 10\n", ""), "[swarm] with n"),
    ("shape missing", _edit('shape = "star"\n', ""), "stages[0].shape is required"),
    ("top-level key below [swarm]", _edit("n = 10", 'n = 10\ncontroller = "hungarian"'),
     "swarm.controller: 'controller' is a top-level key, but it comes after a [swarm] header"),
    ("top-level key below [[stages]]", GOOD + "dt = 0.05\n", "stages[0].dt: 'dt' is a top-level key"),
    ("robot file missing", _edit('world = "kinematic"', 'world = "kinematic"\nrobot = {urdf = "gone.urdf"}'),
     "bad.toml: robot.urdf = 'gone.urdf': no such file"),
    ("a parameter of another controller", _edit('world = "kinematic"', 'world = "kinematic"\ncontroller = "task-swap"')
     + "[params]\nrho_0 = 0.4\n", "params.rho_0 is a parameter of meanshift, not of controller 'task-swap'"),
    ("[stages] for [[stages]]", GOOD.replace("[[stages]]", "[stages]"), "[stages] is a single table; write each "
     "stage under [[stages]]"),
    ("a sweep run as a scenario", 'base = "small_star"\n[grid]\nn = [10]\n', "this is a sweep file"),
]


def _main(argv, capsys):
    status = cli.main(argv)
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def assert_clean_failure(status, err, fragment, out):
    assert status == 2, (status, err)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    assert fragment in err, err
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize("case, text, fragment", SCENARIO_CASES, ids=[c[0] for c in SCENARIO_CASES])
def test_bad_scenario(tmp_path, capsys, monkeypatch, case, text, fragment):
    monkeypatch.chdir(tmp_path)
    if text is None:
        (tmp_path / "bad.toml").write_bytes(GOOD.encode() + b'name2 = "\xff"\n')
    else:
        (tmp_path / "bad.toml").write_text(text)
    status, _, err = _main(["run", "bad.toml", "--out", "out"], capsys)
    assert_clean_failure(status, err, fragment, tmp_path / "out")
    assert "bad.toml" in err


def _shape_files(tmp_path):
    (tmp_path / "garbage.png").write_bytes(b"this is not a png")
    from PIL import Image

    Image.new("L", (40, 40), 255).save(tmp_path / "white.png")
    (tmp_path / "header.csv").write_text("a,b\n0,0\n1,0\n")
    (tmp_path / "nan.csv").write_text("x,y\n0,0\nnan,0\n")
    (tmp_path / "three.csv").write_text("x,y\n0,0\n1,0\n2,0\n")
    (tmp_path / "open.svg").write_text('<svg xmlns="http://www.w3.org/2000/svg"><path d="M 0 0 L 10 0 L 10 10"/></svg>')
    (tmp_path / "taken.csv").write_text("x,y\n")
    (tmp_path / "folder").mkdir()
    (tmp_path / "ours").mkdir()
    (tmp_path / "ours" / "summary.json").write_text("{}")


CLI_CASES = [
    ("unreadable image", ["shapes", "export", "garbage.png", "--n", "10", "--out", "o/t.csv"], "garbage.png"),
    ("empty image", ["shapes", "export", "white.png", "--n", "10", "--out", "o/t.csv"], "white.png"),
    ("csv wrong header", ["shapes", "export", "header.csv", "--n", "2", "--out", "o/t.csv"], "x,y"),
    ("csv with NaN", ["shapes", "export", "nan.csv", "--n", "2", "--out", "o/t.csv"], "nan.csv"),
    ("n differs from point list", ["shapes", "export", "three.csv", "--n", "5", "--out", "o/t.csv"], "3"),
    ("svg without closed path", ["shapes", "show", "open.svg", "--n", "10", "--out", "o/t.png"], "open.svg"),
    ("n below 1", ["shapes", "export", "star", "--n", "0", "--out", "o/t.csv"], "--n"),
    ("n of a billion", ["shapes", "export", "star", "--n", "1000000000", "--out", "o/t.csv"], "max_targets"),
    ("spacing not positive", ["shapes", "export", "star", "--n", "10", "--spacing", "0", "--out", "o/t.csv"], "--spacing"),
    ("unknown shape name", ["shapes", "show", "hexagon", "--n", "10", "--out", "o/t.png"], "star"),
    ("show without suffix", ["shapes", "show", "star", "--n", "10", "--out", "o/t"], "no suffix"),
    ("show unknown suffix", ["shapes", "show", "star", "--n", "10", "--out", "o/t.xyz"], ".xyz is not one"),
    ("show into a folder", ["shapes", "show", "star", "--n", "10", "--out", "folder"], "is a folder"),
    ("export over a file", ["shapes", "export", "star", "--n", "10", "--out", "taken.csv"], "--force to overwrite"),
    ("empty out", ["shapes", "export", "star", "--n", "10", "--out", ""], "--out must name"),
    ("non-writable out", ["shapes", "export", "star", "--n", "10", "--out", "/proc/o/t.csv"], "not writable"),
    ("run into a file", ["run", "small_star", "--out", "three.csv/out"], "is a file"),
    ("run out is a file", ["run", "small_star", "--out", "three.csv"], "is a file, not a folder"),
    ("run out not empty", ["run", "small_star", "--out", "ours"], "--force to replace"),
    ("run out not ours", ["run", "small_star", "--out", "ours", "--force"], "did not write"),
    ("run empty out", ["run", "small_star", "--out", " "], "--out must name"),
    ("negative --seed", ["run", "small_star", "--out", "o", "--seed", "-1"], "expected an integer >= 0"),
    ("unknown scenario", ["run", "nosuch.toml", "--out", "o"], "not found"),
    ("a shipped sweep run as a scenario", ["run", "fig5c", "--out", "o"], "run it with `swarm-bullet sweep fig5c"),
    ("a scenario swept", ["sweep", "small_star", "--out", "o"], "run it with `swarm-bullet run small_star"),
    ("demo robot file missing", ["demo", "ral", "--robot", "gone.urdf", "--out", "o"], "robot 'gone.urdf': no such file"),
    ("bad workers", ["sweep", "fig5c", "--out", "o", "--workers", "0"], "--workers: expected an integer >= 1"),
    ("unknown command", ["fly"], "invalid choice"),
    ("missing --out", ["run", "small_star"], "--out"),
    ("report without trials", ["report", "folder"], "no trials.csv"),
]


@pytest.mark.parametrize("case, args, fragment", CLI_CASES, ids=[c[0] for c in CLI_CASES])
def test_bad_cli_input(tmp_path, capsys, monkeypatch, case, args, fragment):
    monkeypatch.chdir(tmp_path)
    _shape_files(tmp_path)
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    status, _, err = _main(args, capsys)
    assert_clean_failure(status, err, fragment, tmp_path / "o")
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before     # nothing written


def test_run_force_replaces_the_old_run_whole(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(GOOD)
    assert _main(["run", "s.toml", "--out", "o"], capsys)[0] == 0
    (tmp_path / "o" / "contacts.csv").write_text("t,stage,i,j\n")         # as a bullet run leaves it
    status, _, err = _main(["run", "s.toml", "--out", "o"], capsys)
    assert status == 2 and "--force" in err
    assert _main(["run", "s.toml", "--out", "o", "--force"], capsys)[0] == 0
    assert not (tmp_path / "o" / "contacts.csv").exists()                 # no mix of two runs
    assert (tmp_path / "o" / "summary.json").is_file()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_export_force_overwrites(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "t.csv").write_text("old\n")
    assert _main(["shapes", "export", "star", "--n", "10", "--out", "t.csv", "--force"], capsys)[0] == 0
    assert (tmp_path / "t.csv").read_text().startswith("x,y")


def test_sweep_grid_with_no_trials(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text('base = "small_star"\n[grid]\nshape = []\n')
    status, _, err = _main(["sweep", "s.toml", "--out", "o"], capsys)
    assert_clean_failure(status, err, "grid.shape is empty", tmp_path / "o")


def _subprocess(args, cwd):
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "swarm_bullet", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=120, env=env, check=False)


@pytest.mark.parametrize("args, fragment", [
    (["run", "bad.toml", "--out", "out"], "bad.toml: unknown key 'wrold'; did you mean 'world'?"),
    (["run", "bad.toml", "--out", "out", "--seed", "x"], "argument --seed"),
])
def test_the_real_command_line(tmp_path, args, fragment):
    (tmp_path / "bad.toml").write_text(_edit('world = "kinematic"', 'wrold = "kinematic"'))
    res = _subprocess(args, tmp_path)
    assert res.returncode == 2, res.stderr
    assert res.stderr.count("\n") == 1 and res.stderr.startswith("error: ") and fragment in res.stderr
    assert res.stdout == "" and not (tmp_path / "out").exists()


def test_gui_without_a_display_is_an_error_line(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("DISPLAY", raising=False)
    for argv in (["demo", "ral", "--out", "o", "--gui"], ["run", "ral", "--out", "o", "--gui"]):
        status, _, err = _main(argv, capsys)
        assert_clean_failure(status, err, "gui=True needs a display", tmp_path / "o")

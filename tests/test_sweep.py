import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from swarm_bullet.cli import main
from swarm_bullet.errors import InputError
from swarm_bullet.sweep import KEYS, load_sweep, read_trials, run_sweep, trial_id

SWEEP = """
base = "small_star"
[grid]
controller = ["meanshift"]
shape = ["star", "text:L"]
n = [10, 12]
seeds = {seeds}
"""


def _write(tmp_path, seeds=2, text=SWEEP):
    path = tmp_path / "sweep.toml"
    path.write_text(text.format(seeds=seeds))
    return path


def _rows(out):
    with open(out / "trials.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def _comparable(rows):
    return sorted(tuple(v for k, v in r.items() if k != "wall_time_s") for r in rows)


def test_sweep_writes_one_row_per_trial_and_resumes(tmp_path):
    sweep = load_sweep(_write(tmp_path))
    assert len(sweep.trials()) == 8
    out = tmp_path / "out"
    run_sweep(sweep, out, workers=1, progress=False)
    first = _rows(out)
    assert len(first) == 8 and all(r["error"] == "" for r in first)
    assert {tuple(r[k] for k in KEYS) for r in first} == {tuple(map(str, k)) for k in sweep.trials()}
    assert len(list((out / "series").glob("*.csv"))) == 8
    run_sweep(sweep, out, workers=1, progress=False)          # nothing left to do: nothing repeated
    assert _rows(out) == first


def test_sweep_killed_half_way_then_rerun_has_every_trial_exactly_once(tmp_path):
    path = _write(tmp_path, seeds=3)                          # 12 trials
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "swarm_bullet", "sweep", str(path), "--out", str(out), "--workers", "1"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline:
        assert proc.poll() is None, proc.stderr.read().decode()          # a dead child fails at once
        if (out / "trials.csv").is_file() and len(_rows(out)) >= 3:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    proc.stderr.close()
    partial = len(_rows(out))
    assert 3 <= partial < 12, partial
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 0
    keys = [tuple(r[k] for k in KEYS) for r in _rows(out)]
    assert len(keys) == 12 and len(set(keys)) == 12
    assert (out / "table.md").is_file() and (out / "m2_vs_n.png").is_file()


def test_dask_local_cluster_gives_the_same_rows_as_the_process_pool(tmp_path):
    distributed = pytest.importorskip("distributed")
    sweep = load_sweep(_write(tmp_path, seeds=1))
    run_sweep(sweep, tmp_path / "pool", workers=2, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        run_sweep(sweep, tmp_path / "dask", scheduler=client, progress=False)
    assert _comparable(_rows(tmp_path / "dask")) == _comparable(_rows(tmp_path / "pool"))
    assert len(_rows(tmp_path / "dask")) == 4


def test_a_failed_trial_is_a_row_not_a_dead_sweep(tmp_path, monkeypatch):
    from swarm_bullet import runner

    real = runner.run_scenario

    def flaky(scenario, **kw):
        if scenario.n == 12 and scenario.stages[0].shape == "star":
            raise RuntimeError("boom")
        return real(scenario, **kw)

    monkeypatch.setattr(runner, "run_scenario", flaky)
    sweep = load_sweep(_write(tmp_path, seeds=1))
    run_sweep(sweep, tmp_path / "out", workers=1, progress=False)
    rows = read_trials(tmp_path / "out")
    assert len(rows) == 4
    failed = [r for r in rows if r["error"]]
    assert len(failed) == 1 and "RuntimeError: boom" in failed[0]["error"]


BAD_SWEEPS = [
    ('base = "small_star"\n[grid]\nn = []\n', "grid.n is empty"),
    ('base = "small_star"\n[grid]\nseed = 3\n', "did you mean 'seeds'"),
    ('base = "small_star"\n[grid]\ncontroller = ["nope"]\n', "grid.controller = 'nope': controller must be one of"),
    ('base = "nowhere.toml"\n', "not found"),
    ('[grid]\nn = [3]\n', "base must name a scenario"),
    ('[grid]\nn = [3]\nbase = "small_star"\n', "grid.base: base comes after the [grid] header"),
    ('base = "fig5c"\n[grid]\nn = [3]\n', "base = 'fig5c' is a sweep, not a scenario (its own base is 'fig5_dna.toml')"),
    ('base = "small_star"\n[grid]\nshape = ["no-such-shape"]\n', "no-such-shape"),
    ('base = "small_star"\n[grid]\nseeds = [-1, 2]\n', "grid.seeds must hold integers >= 0, got -1"),
    ('base = "small_star"\n[grid]\nseeds = [1, 1]\n', "grid.seeds holds 1 twice"),
    ('base = "small_star"\n[grid]\nn = [10, 10]\n', "grid.n holds 10 twice"),
    ('base = "small_star"\n[grid]\nseeds = 0\n', "grid.seeds must be a count >= 1"),
    ('base = "small_star"\n[grid]\nshape = ["pts.csv"]\nn = [3, 4]\n', "grid.shape = 'pts.csv' with n = 4"),
    ('base = "small_star"\n[grid]\n"params.rho0" = [0.4]\n', "grid.params.rho0 = 0.4: unknown key 'params.rho0'"),
    ('base = "small_star"\n[grid]\n"params.rho_0" = ["high"]\n', "grid.params.rho_0 = 'high': params.rho_0 must be a number"),
    ('base = "small_star"\n[grid]\nparams.rho_0 = [-1]\n', "grid.params.rho_0 = -1"),
    ('base = "small_star"\n[grid]\n"bullet.physics_hz" = [1e9]\n', "grid.bullet.physics_hz = 1000000000.0"),
    ('base = "small_star"\n[grid]\n"faults.message_loss" = [1.5]\n', "grid.faults.message_loss = 1.5"),
    ('base = "small_star"\n[grid]\nworld = ["mujoco"]\n', "grid.world = 'mujoco': world must be one of"),
    ('base = "small_star"\n[grid]\ndt = [0.1, "x"]\n', "grid.dt = 'x': dt must be a number"),
    ('base = "small_star"\n[grid]\nwrold = ["bullet"]\n', "unknown key 'grid.wrold'; did you mean 'world'?"),
    ('base = "small_star"\n[grid]\n"parms.rho_0" = [0.4]\n', "did you mean 'params.KEY'?"),
    ('base = "small_star"\n[grid]\ncontroller = ["meanshift", "hungarian"]\n"faults.message_loss" = [0.1]\n',
     "controller = 'hungarian', faults.message_loss = 0.1: faults.message_loss needs a controller that broadcasts"),
    ('base = "small_star"\n[grid]\nseeds = 1000000\nn = [10, 11]\n', "max_trials"),
]


@pytest.mark.parametrize("text, message", BAD_SWEEPS, ids=[m for _, m in BAD_SWEEPS])
def test_bad_sweeps_exit_2_naming_the_key(tmp_path, capsys, monkeypatch, text, message):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "bad.toml"
    path.write_text(text)
    (tmp_path / "pts.csv").write_text("x,y\n0,0\n1,0\n2,0\n")
    with pytest.raises(InputError) as err:
        load_sweep(path)
    assert message in str(err.value) and str(err.value).startswith(str(path))
    assert main(["sweep", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and message in err
    assert not (tmp_path / "o").exists()


def test_any_scenario_key_is_a_grid_axis_and_a_column(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('base = "small_star"\n[grid]\nn = [10]\nseeds = [0]\n"params.rho_0" = [0.4, 0.6]\n'
                    'dt = [0.1, 0.2]\nstart = ["grid"]\n"stages.timeout" = [60]\n')
    sweep = load_sweep(path)
    assert sweep.axes == KEYS + ("params.rho_0", "dt", "start", "stages.timeout")
    scenarios = list(sweep.scenarios.values())
    assert {(sc.params["rho_0"], sc.dt) for sc in scenarios} == {(0.4, 0.1), (0.4, 0.2), (0.6, 0.1), (0.6, 0.2)}
    assert all(sc.start == "grid" and sc.stages[0].timeout == 60 for sc in scenarios)
    out = tmp_path / "out"
    run_sweep(sweep, out, workers=1, progress=False)
    rows = _rows(out)
    assert list(rows[0])[4:8] == ["params.rho_0", "dt", "start", "stages.timeout"]
    assert sorted((r["params.rho_0"], r["dt"]) for r in rows) == [("0.4", "0.1"), ("0.4", "0.2"), ("0.6", "0.1"), ("0.6", "0.2")]
    run_sweep(sweep, out, workers=1, progress=False)               # resume: nothing repeated
    assert len(_rows(out)) == 4
    variants = {r["variant"] for r in read_trials(out)}
    assert "meanshift params.rho_0=0.4 dt=0.2 start=grid stages.timeout=60" in variants
    other = tmp_path / "other.toml"                                  # other axes: not this folder's sweep
    other.write_text('base = "small_star"\n[grid]\nn = [10]\nseeds = [0]\n')
    before = (out / "trials.csv").read_bytes()
    with pytest.raises(InputError, match="not this sweep's"):
        run_sweep(load_sweep(other), out, workers=1, progress=False)
    assert (out / "trials.csv").read_bytes() == before


def test_trial_ids_are_safe_file_names_and_never_collide():
    keys = [("meanshift", s, "10", "0") for s in ("text:A B", "text:A_B", "text_A_B", "../x", "a__b", "é", "x" * 300)]
    ids = [trial_id(k) for k in keys]
    assert len(set(ids)) == len(ids)
    assert all(set(i) <= set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_.") for i in ids)
    assert all(len(i) <= 120 and "/" not in i and not i.startswith(".") for i in ids)
    assert trial_id(("meanshift", "star", "10", "0")) == "meanshift__star__n10__s0"


def test_a_foreign_trials_csv_is_refused_not_modified(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "trials.csv").write_text("name,score\nbob,3\n")
    with pytest.raises(InputError, match="not a trials.csv written by swarm-bullet"):
        run_sweep(load_sweep(_write(tmp_path, seeds=1)), out, workers=1, progress=False)
    assert (out / "trials.csv").read_text() == "name,score\nbob,3\n" and sorted(os.listdir(out)) == ["trials.csv"]


@pytest.mark.parametrize("address, message", [
    ("garbage here", "expected tcp://HOST:PORT"),
    ("http://127.0.0.1:8787", "is a web address"),
    ("tcp://127.0.0.1:99999", "tcp://HOST:PORT"),
    ("tcp://127.0.0.1:1", "cannot connect"),
    ("silent", "no answer within 0.5 s"),
])
def test_a_bad_scheduler_is_an_error_line_and_leaves_nothing(tmp_path, capsys, monkeypatch, address, message):
    pytest.importorskip("distributed")
    import socket

    monkeypatch.setenv("SWARM_BULLET_SCHEDULER_TIMEOUT", "0.5")
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)                                  # accepts (the kernel does), never answers
    if address == "silent":
        address = f"tcp://127.0.0.1:{server.getsockname()[1]}"
    t0 = time.perf_counter()
    status = main(["sweep", str(_write(tmp_path, seeds=1)), "--out", str(tmp_path / "o"), "--scheduler", address])
    server.close()
    err = capsys.readouterr().err
    assert status == 2 and err.startswith("error: ") and err.count("\n") == 1 and message in err, err
    assert time.perf_counter() - t0 < 20
    assert not (tmp_path / "o").exists()


def test_a_sweep_whose_trials_all_fail_exits_non_zero(tmp_path, capsys, monkeypatch):
    from swarm_bullet import runner

    def broken(scenario, **kw):
        raise RuntimeError("boom")

    monkeypatch.setattr(runner, "run_scenario", broken)
    status = main(["sweep", str(_write(tmp_path, seeds=1)), "--out", str(tmp_path / "o"), "--workers", "1"])
    err = capsys.readouterr().err
    assert status == 1 and "error: every trial failed (4)" in err and "RuntimeError: boom" in err


def test_a_sweep_whose_trials_all_refuse_their_input_exits_2_and_leaves_nothing(tmp_path, capsys, monkeypatch):
    from swarm_bullet import runner

    def refuses(scenario, **kw):
        raise InputError("cannot place 10 robots")

    monkeypatch.setattr(runner, "run_scenario", refuses)
    status = main(["sweep", str(_write(tmp_path, seeds=1)), "--out", str(tmp_path / "o"), "--workers", "1"])
    err = capsys.readouterr().err
    assert status == 2 and err.startswith("error: ") and "every trial failed (4)" in err and "cannot place" in err
    assert not (tmp_path / "o").exists()


@pytest.fixture(scope="module")
def finished_sweep(tmp_path_factory):
    """A finished 4-trial sweep's folder, made once; each test damages its own copy."""
    folder = tmp_path_factory.mktemp("finished")
    out = folder / "out"
    run_sweep(load_sweep(_write(folder, seeds=1, text=SWEEP.replace('"text:L"', '"dna"'))), out, workers=1,
              progress=False)
    return out


def _good_out(tmp_path, finished):
    import shutil

    return Path(shutil.copytree(finished, tmp_path / "out"))


@pytest.mark.parametrize("damage, message", [
    (lambda t: t[:-25], "line 5: the last row has no line end"),             # truncated mid-row
    (lambda t: t.rstrip("\n").rsplit(",", 4)[0] + "\n", "line 5: 12 cells, expected 16"),
    (lambda t: t + "garbage\n", "line 6: 1 cells, expected 16"),
    (lambda t: t.replace(",True,", ",maybe,", 1), "line 2: column converged must be a number"),
    (lambda t: t.replace("meanshift", "mean\0shift", 1), "line 2: holds a NUL byte"),
    (lambda t: t.encode("utf-8").replace(b"meanshift", b"mean\xffshift", 1), "line 2: not UTF-8"),
    (lambda t: "a,b,c\n" + t, "line 1: not a trials.csv"),
    (lambda t: "", "empty; no header"),
    (lambda t: t.replace(",10,0,", ",ten,0,", 1), "column n must be a whole number"),
    (lambda t: t.replace(",10,0,", ",10,-1,", 1), "column seed must be a whole number >= 0"),
])
def test_report_reads_trials_csv_defensively(tmp_path, capsys, finished_sweep, damage, message):
    out = _good_out(tmp_path, finished_sweep)
    text = (out / "trials.csv").read_text()
    damaged = damage(text)
    (out / "trials.csv").write_bytes(damaged if isinstance(damaged, bytes) else damaged.encode())
    assert main(["report", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and message in err and "trials.csv" in err, err


@pytest.mark.parametrize("content, message", [
    ("t,m1\n0,0.5\nx,y\n", "line 3: expected two numbers"),
    ("what\n", "line 1: expected the header t,m1"),
    (b"t,m1\n\xff\n", "not a series file"),
    ("t,m1\n0,nan\n", "must be finite"),
])
def test_report_refuses_a_corrupt_series_file(tmp_path, capsys, finished_sweep, content, message):
    out = _good_out(tmp_path, finished_sweep)
    series = min((out / "series").glob("*.csv"))
    series.write_bytes(content if isinstance(content, bytes) else content.encode())
    assert main(["report", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err and series.name in err, err


def test_every_shipped_sweep_validates():
    import tomllib

    from swarm_bullet.data import data_dir

    sweeps = [p for p in sorted(data_dir("scenarios").glob("*.toml")) if "base" in tomllib.loads(p.read_text())]
    assert any(p.name == "fig5c.toml" for p in sweeps)
    for path in sweeps:
        assert load_sweep(path).trials()


def test_a_one_robot_sweep_reports(tmp_path, capsys):
    path = tmp_path / "one.toml"                 # its min pair distance is inf (found by fuzz_inputs.py)
    path.write_text('base = "small_star"\n[grid]\nn = 1\nseeds = [0]\n')
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--workers", "1"]) == 0
    assert read_trials(tmp_path / "o")[0]["min_pair_distance_m"] == float("inf")


def test_force_starts_a_sweep_afresh_and_resume_keeps_the_folder(tmp_path, capsys):
    path = tmp_path / "one.toml"
    path.write_text('base = "small_star"\n[grid]\nn = [10]\nseeds = [0]\n"stages.timeout" = [30]\n')
    out = tmp_path / "o"
    argv = ["sweep", str(path), "--out", str(out), "--workers", "1"]
    assert main(argv) == 0
    (out / "notes.txt").write_text("left by the user")
    assert main(argv) == 0 and (out / "notes.txt").is_file()          # a resume touches nothing else
    assert main(argv + ["--force"]) == 0
    assert not (out / "notes.txt").exists() and len(_rows(out)) == 1
    assert "1/1 trials" in capsys.readouterr().out


def test_report_panels_say_what_they_pool_and_show_the_median(finished_sweep):
    from swarm_bullet.report import _m1_figure, _m2_figure

    rows = [dict(r, controller=r["variant"]) for r in read_trials(finished_sweep)]
    m1 = _m1_figure(finished_sweep, rows, ["meanshift"], [10, 12])
    assert [ax.get_title() for ax in m1.axes] == ["2 shapes pooled, n = 10: mean M1 ± 2σ",
                                                  "2 shapes pooled, n = 12: mean M1 ± 2σ"]
    assert m1.axes[0].get_legend().get_texts()[0].get_text() == "meanshift (2 trials)"
    m2 = _m2_figure(rows, ["meanshift"], ["dna", "star"], [10, 12])
    assert [ax.get_title() for ax in m2.axes] == ["dna: converged trials", "star: converged trials"]
    counts = [t.get_text() for t in m2.axes[0].texts]
    assert len(counts) == 2 and all(c.endswith("/1") for c in counts)     # converged / trials per box
    import matplotlib

    default = matplotlib.rcParams["boxplot.medianprops.color"]        # C1: invisible on the second box
    colours = {line.get_color() for ax in m2.axes for line in ax.lines}
    assert default not in colours and "black" in colours

"""``swarm-bullet robot show`` and ``robot check`` (swarm_bullet.robot_cli)."""

import argparse

import pytest
from test_robot_description import RADIUS, write_package

from swarm_bullet.errors import InputError
from swarm_bullet.robot_cli import add_robot_commands, check_tracking, load_robot, robot_entry
from swarm_bullet.robots import ROBOT_PROFILES, RobotTable, profile_from_table


@pytest.fixture(autouse=True)
def _own_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SWARM_BULLET_CACHE", str(tmp_path / "cache"))


def run(argv):
    parser = argparse.ArgumentParser(prog="swarm-bullet")
    add_robot_commands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    args.func(args)


def test_show_prints_geometry_and_writes_the_footprint(tmp_path, capsys):
    out = tmp_path / "burger.png"
    run(["robot", "show", "turtlebot3-burger", "--out", str(out)])
    text = capsys.readouterr().out
    assert "r_body            0.1237 m" in text and "wheel separation  0.1600 m" in text
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_show_keeps_an_existing_figure_without_force_and_takes_the_suffix_as_format(tmp_path, capsys,
                                                                                       monkeypatch):
    from swarm_bullet.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["robot", "show", "paper-sim"]) == 0
    default = tmp_path / "paper-sim-footprint.png"
    before = default.read_bytes()
    capsys.readouterr()
    assert main(["robot", "show", "paper-sim"]) == 2                     # the default name is taken
    assert "--force to overwrite" in capsys.readouterr().err and default.read_bytes() == before
    assert main(["robot", "show", "paper-sim", "--force"]) == 0
    assert main(["robot", "show", "paper-sim", "--out", "fp.svg"]) == 0
    assert (tmp_path / "fp.svg").read_text().startswith("<?xml")
    assert main(["robot", "show", "paper-sim", "--out", "fp.xyz"]) == 2
    assert ".xyz is not one matplotlib writes" in capsys.readouterr().err
    assert not (tmp_path / "fp.xyz").exists()


def test_show_a_xacro_file_with_arguments(tmp_path, capsys):
    urdf = write_package(tmp_path / "ws", wheels="stl")
    out = tmp_path / "mine.png"
    run(["robot", "show", str(urdf), "--xacro-arg", "namespace=r2_", "--out", str(out)])
    text = capsys.readouterr().out
    assert "r2_wheel_left_joint (left), r2_wheel_right_joint (right)" in text
    assert f"wheel radius      {RADIUS:.4f} m" in text
    assert "no <inertial>     r2_base_footprint, r2_imu_link" in text
    assert out.is_file()


def test_show_reads_a_scenario_file(tmp_path, capsys):
    urdf = write_package(tmp_path / "ws")
    scenario = tmp_path / "run.toml"
    scenario.write_text(f'robot = {{urdf = "{urdf.relative_to(tmp_path)}", v_max = 0.3}}\n')
    run(["robot", "show", str(scenario), "--out", str(tmp_path / "s.png")])
    assert "v_max             0.300 m/s" in capsys.readouterr().out


@pytest.mark.parametrize("robot", ["turtlebot3-burger", "turtlebot3-waffle-pi", "derived"])
def test_check_tracks_within_5_percent(tmp_path, robot):
    if robot == "derived":
        profile = profile_from_table(RobotTable(urdf=str(write_package(tmp_path / "ws", wheels="stl"))), tmp_path)
    else:
        profile = ROBOT_PROFILES[robot]
    rows = check_tracking(profile)
    assert [r["phase"] for r in rows] == ["straight", "turn in place"]
    assert rows[0]["v_cmd"] == pytest.approx(profile.v_max) and rows[1]["omega_cmd"] == pytest.approx(profile.omega_max)
    assert max(r["error"] for r in rows) < 0.05


def test_check_exits_1_when_the_profile_is_wrong(tmp_path, capsys):
    urdf = write_package(tmp_path / "ws")
    scenario = tmp_path / "wrong.toml"
    scenario.write_text(f'robot = {{urdf = "{urdf}", wheel_radius = {2 * RADIUS}}}\n')   # twice the real one
    with pytest.raises(SystemExit) as exc:
        run(["robot", "check", str(scenario)])
    assert exc.value.code == 1
    assert "FAIL: tracking off by" in capsys.readouterr().out


def test_bad_robot_arguments(tmp_path):
    with pytest.raises(InputError, match="expected a profile name"):
        load_robot("turtlebot4")
    with pytest.raises(InputError, match="apply to a URDF file"):
        load_robot("turtlebot3-burger", xacro_args=["a=b"])
    with pytest.raises(InputError, match="NAME=VALUE"):
        load_robot(str(write_package(tmp_path)), xacro_args=["namespace"])
    with pytest.raises(InputError, match="URDF not found"):
        load_robot(str(tmp_path / "none.urdf"))
    assert not list(tmp_path.glob("*.png"))


def test_robot_entry_puts_a_robot_argument_into_a_scenario(tmp_path, monkeypatch):
    from swarm_bullet.scenario import parse_scenario, read_toml

    urdf = write_package(tmp_path)
    monkeypatch.chdir(urdf.parent)
    assert robot_entry("turtlebot3-waffle-pi") == "turtlebot3-waffle-pi"
    entry = robot_entry(urdf.name)                       # relative to where the user stands
    assert entry == {"urdf": str(urdf.resolve())}
    path, data = read_toml("ral")
    sc = parse_scenario({**data, "robot": entry}, str(path))
    assert sc.robot.description is not None and sc.robot.r_body == pytest.approx(sc.robot.description.r_body)
    with pytest.raises(InputError, match="expected a profile name"):
        robot_entry("turtlebot4")
    with pytest.raises(InputError, match=r"robot 'none\.urdf': no such file"):   # named as the user gave it
        robot_entry("none.urdf")


def test_the_demo_takes_another_robot_and_widens_its_avoidance_range():
    from swarm_bullet.scenario import controller_params, load_scenario

    burger = load_scenario("ral")
    waffle = load_scenario("ral", seed=3, overrides={"robot": robot_entry("turtlebot3-waffle-pi")})
    assert waffle.robot.name == "turtlebot3-waffle-pi" and waffle.seed == 3
    assert controller_params(burger).r_avoid == 0.5
    assert controller_params(waffle).r_avoid == 0.6          # min(2 r_body + 0.2, spacing 0.6)

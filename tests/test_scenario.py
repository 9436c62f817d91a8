import tomllib

import pytest

from swarm_bullet.data import data_dir
from swarm_bullet.errors import InputError
from swarm_bullet.scenario import load_scenario, parse_scenario

BASE = {"swarm": {"n": 10}, "stages": [{"shape": "star"}]}


def _with(**changes):
    data = {"swarm": dict(BASE["swarm"]), "stages": [dict(BASE["stages"][0])]}
    for key, value in changes.items():
        data[key] = value
    return data


def test_defaults():
    sc = parse_scenario(_with(), "x.toml")
    assert (sc.world, sc.robot.name, sc.controller, sc.dt, sc.start, sc.n) == ("kinematic", "paper-sim", "meanshift", 0.1, "around", 10)
    assert sc.stages[0].spacing == 1.0 and sc.stages[0].tolerance == 0.05


@pytest.mark.parametrize("data, message", [
    (_with(wrold="bullet"), "unknown key 'wrold'; did you mean 'world'?"),
    (_with(world="mujoco"), "world must be one of"),
    (_with(controller="nope"), "controller must be one of"),
    (_with(robot="roomba"), "robot must be one of"),
    (_with(dt=0), "dt must be > 0"),
    (_with(dt="fast"), "dt must be a number"),
    (_with(swarm={"n": -3}), "swarm.n must be >= 1, got -3"),
    (_with(swarm={"n": 2.5}), "swarm.n must be a whole number"),
    (_with(swarm={}), "swarm.n is required"),
    (_with(stages=[]), "at least one [[stages]]"),
    (_with(stages=[{"shape": "star", "spacing": -1}]), "stages[0].spacing must be > 0, got -1"),
    (_with(stages=[{"spacing": 1}]), "stages[0].shape is required"),
    (_with(stages=[{"shape": "star", "timout": 3}]), "did you mean 'timeout'"),
    (_with(params={"rho0": 0.5}), "unknown key 'params.rho0'; did you mean 'rho_0'?"),
    (_with(params={"v_max": -1.0}), "params.v_max must be > 0"),
])
def test_bad_scenarios_name_the_key(data, message):
    with pytest.raises(InputError) as err:
        parse_scenario(data, "x.toml")
    assert message in str(err.value)
    assert str(err.value).startswith("x.toml")


def test_robot_profile_sets_body_and_caps_speed():
    from swarm_bullet.scenario import controller_params

    sc = parse_scenario(_with(robot="turtlebot3-burger", preset="paper-experiment",
                              stages=[{"shape": "star", "spacing": 0.6}]), "x.toml")
    params = controller_params(sc)
    assert params.r_body == pytest.approx(0.1237)
    assert params.v_max == pytest.approx(0.2)       # the experiment's 0.2 m/s < the Burger's 0.22 m/s


def test_every_shipped_scenario_validates():
    files = sorted(data_dir("scenarios").glob("*.toml"))
    assert len(files) >= 5
    for path in files:
        with open(path, "rb") as fh:
            if "base" in tomllib.load(fh):          # a sweep file (fig5c, fig6): tested in test_sweep.py
                continue
        sc = load_scenario(path)
        assert sc.n >= 1 and sc.stages


def test_shipped_scenario_by_name_and_seed_override():
    sc = load_scenario("fig5_star", seed=11)
    assert sc.seed == 11 and sc.stages[0].shape == "star" and sc.n == 200


def test_a_budget_names_its_limit_and_its_override(monkeypatch):
    monkeypatch.setenv("SWARM_BULLET_MAX_ROBOTS", "5")
    with pytest.raises(InputError, match="swarm.n asks for 10 robots in a swarm, above the limit of 5 "
                                         r"\(max_robots\).*SWARM_BULLET_MAX_ROBOTS=N"):
        parse_scenario(_with(), "x.toml")
    monkeypatch.setenv("SWARM_BULLET_MAX_ROBOTS", "many")
    with pytest.raises(InputError, match="SWARM_BULLET_MAX_ROBOTS must be a whole number"):
        parse_scenario(_with(), "x.toml")


def test_the_kinematic_world_allows_20000_robots():
    sc = parse_scenario(_with(swarm={"n": 20_000}, stages=[{"shape": "star", "spacing": 0.5}],
                              params={"r_s": 0.8}), "x.toml")
    assert sc.n == 20_000


def test_bullet_options_are_typed_in_every_world_and_timed_in_the_bullet_one():
    sc = parse_scenario(_with(dt=0.001, bullet={"physics_hz": 100.0}), "x.toml")     # kinematic: 0.1 steps is fine
    assert sc.bullet == {"physics_hz": 100.0}
    with pytest.raises(InputError, match="whole number of physics steps"):
        parse_scenario(_with(dt=0.001, world="bullet"), "x.toml")
    with pytest.raises(InputError, match="bullet.gui must be true or false"):
        parse_scenario(_with(bullet={"gui": "no"}), "x.toml")
    assert parse_scenario(_with(world="bullet", bullet={"gui": False, "physics_hz": 200}), "x.toml").bullet == \
        {"gui": False, "physics_hz": 200.0}


def test_params_take_their_types_from_the_controller_dataclass():
    sc = parse_scenario(_with(params={"rho_0": 1, "capture": False}), "x.toml")
    from swarm_bullet.scenario import controller_params

    params = controller_params(sc)
    assert params.rho_0 == 1.0 and isinstance(params.rho_0, float) and params.capture is False
    with pytest.raises(InputError, match="params.capture must be true or false, got 'no'"):
        parse_scenario(_with(params={"capture": "no"}), "x.toml")
    with pytest.raises(InputError, match="preset must be one of 'paper-sim', 'paper-experiment', got 'fast'"):
        parse_scenario(_with(controller="hungarian", preset="fast"), "x.toml")


def test_a_replaced_bullet_table_reaches_the_world():
    """dataclasses.replace(scenario, bullet={...}) on a scenario whose world is bullet sets the world's options
    (they are parsed from the table the scenario carries, not only when the file was loaded)."""
    from dataclasses import replace

    from swarm_bullet.worlds import world_options

    sc = load_scenario("ral.toml")
    assert sc.world == "bullet" and world_options(sc) == sc.world_options
    changed = replace(sc, bullet={**sc.bullet, "physics_hz": 50, "solver_iterations": 20})
    opts = world_options(changed)
    assert (opts.physics_hz, opts.solver_iterations) == (50, 20)
    with pytest.raises(InputError, match="bullet.physics_hzz"):
        world_options(replace(sc, bullet={"physics_hzz": 50}))
    unicycle = parse_scenario({**tomllib.loads((data_dir("scenarios") / "small_star.toml").read_text()),
                               "world": "unicycle", "unicycle": {"k_omega": 3.0}}, "u.toml")
    assert world_options(unicycle).k_omega == 3.0          # a [unicycle] table, parsed at load, is kept

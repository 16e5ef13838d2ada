"""Study configs: defaults, validation messages naming the key, and the CLI's exit codes."""

import subprocess
import sys

import pytest

from rssm_jax.cli import main
from rssm_jax.config import ConfigError, load_config, parse_config


def test_defaults_are_the_papers():
    cfg = parse_config({})
    assert cfg["study"]["runs"] == 100
    assert cfg["study"]["payload_bounds"] == (0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5)
    assert cfg["uncertainty"]["com"] == 0.025 and cfg["human"]["speed"] == 1.6
    assert cfg.t_n == 10.0
    sim = cfg.sim()
    assert sim.stop_time.grid == 32 and sim.supervisor.t_n == 10.0
    assert load_config("configs/table1.toml").digest() != load_config("configs/quick.toml").digest()


def test_dataclass_defaults_are_read_from_their_source_without_jax():
    import dataclasses
    import importlib

    from rssm_jax.config import SCHEMA, _Field

    values = parse_config({}).values
    for table, keys in SCHEMA.items():
        for key, (default, _) in keys.items():
            if isinstance(default, _Field):
                cls = getattr(importlib.import_module(f"rssm_jax.{default.module}"), default.cls)
                field = {f.name: f for f in dataclasses.fields(cls)}[default.name]
                assert values[table][key] == field.default, (table, key)
                assert type(values[table][key]) is type(field.default), (table, key)
    # The CLI validates a config before it sets XLA's flags and imports jax.
    probe = (
        "import sys; from rssm_jax.config import load_config; "
        "load_config('configs/table1.toml'); print('jax' in sys.modules, 'mujoco' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         timeout=120)
    assert out.stdout.split() == ["False", "False"], out.stderr[-2000:]


@pytest.mark.parametrize(
    "toml, message",
    [
        ("[study]\npayload_bounds = [0.0, -0.5]", r"study.payload_bounds: -0.5 is outside \[0.0"),
        ("[study]\nruns = 0", r"study.runs: 0 is outside \[1, 100000\]"),
        ("[uncertainty]\nmass = -0.05", r"uncertainty.mass: -0.05 is outside \[0.0, 1.0\]"),
        ('[human]\nspeed = "fast"', r"human.speed: expected a number, got 'fast'"),
        ("[humans]\nspeed = 1.0", r"\[humans\]: unknown table"),
        ('[study]\nrobot = "ur5"', r"study.robot: unknown key"),
        ('[robot]\nmodel = "ur5"', r'robot.model: expected "panda" or a .xml \(MJCF\) / .urdf'),
        ('[robot]\nzones = [["link2"]]', r"robot.zones: expected a list of \[start, end\]"),
        ("[robot]\ntau_max = [87, -1]", r"robot.tau_max: -1 is outside \(0.0, 100000.0\]"),
        ("[human]\norigin = [0.5]", r"human.origin: expected 2 numbers"),
        ('[task]\nmethod = "affine"', r"task.method: expected one of"),
        ("[stop_time]\nt_min = 0.6", r"stop_time.t_min: 0.6 must be below stop_time.t_wc"),
        ("[study]\nhorizon_s = 5.0", r"study.horizon_s: 5.0 is shorter than the task"),
        ("[plant]\ndt = 0.0", r"plant.dt: 0.0 is outside \(0.0, 0.01\]"),
    ],
)
def test_bad_configs_name_the_key(tmp_path, capsys, toml, message):
    path = tmp_path / "bad.toml"
    path.write_text(toml)
    with pytest.raises(ConfigError, match=message):
        load_config(path)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err and "Traceback" not in err
    assert not out.exists()  # a bad config writes nothing


def test_missing_file(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.toml")]) == 2
    assert "no such config file" in capsys.readouterr().err


@pytest.mark.parametrize("robots", [0, 100_001])
def test_robots_outside_its_range_is_an_error(tmp_path, capsys, monkeypatch, robots):
    monkeypatch.setenv("RSSM_JAX_CACHE", "")  # the CLI sets no cache folder of its own
    out = tmp_path / "out"
    args = ["robustness", "configs/quick.toml", "--robots", str(robots), "--out", str(out)]
    assert main(args) == 2
    assert f"error: --robots: {robots} is outside [1, 100000]" in capsys.readouterr().err
    assert not out.exists()


def test_keys_that_cannot_work_together_are_a_config_error():
    cfg = parse_config({"safety": {"v_h": 1.0}})  # each key in range
    with pytest.raises(ConfigError, match="safety.v_h"):
        cfg.sim()


@pytest.mark.parametrize(
    "tables, message",
    [
        ({"robot": {"model": "nowhere.xml"}}, "robot.model: no such file"),
        ({"robot": {"joints": ["joint1"]}}, "robot.joints, robot.tool_site: only for a model"),
        ({"robot": {"tau_max": [87.0] * 6}}, "robot.tau_max: 6 values for the Panda's 7"),
        ({"robot": {"zones": [["link2", "link9"]]}}, r"robot.zones: .*names 'link9'"),
        ({"robot": {"ready": [0.0] * 6}}, "robot.ready: 6 values for the robot's 7"),
        ({"task": {"q_lo": [-9.0] * 7}}, "task.q_lo, task.q_hi: need q_lo < q_hi inside"),
        ({"human": {"origin": [0.05, 0.0]}}, "human: HumanConfig.origin"),
        ({"robot": {"ready": [9.0] * 7}}, r"robot.ready: outside the joint ranges at joints \[0"),
        ({"task": {"range_fraction": 0.02}}, "task.limit_margin: 0.1 rad leaves no room"),
    ],
)
def test_robot_dependent_errors_name_the_key(tmp_path, capsys, tables, message):
    """Errors that need the robot built: raised by sim()/task(), exit 2 from the CLI."""
    cfg = parse_config(tables, str(tmp_path))
    with pytest.raises(ConfigError, match=message):
        cfg.task()
        cfg.sim()
    path = tmp_path / "bad.toml"
    lines = []
    for table, keys in tables.items():
        lines.append(f"[{table}]")
        lines += [f"{k} = {v!r}".replace("'", '"') for k, v in keys.items()]
    path.write_text("\n".join(lines))
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 2
    assert message.split(":")[0] in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_model_file_path_and_content_in_the_hash(tmp_path):
    from rssm_jax.io import to_mjcf
    from rssm_jax.robot import panda

    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "arm.xml").write_text(to_mjcf(panda()))
    cfg_dir = tmp_path / "configs"
    cfg_dir.mkdir()
    path = cfg_dir / "arm.toml"
    zones = '[["link2", "link4"], ["link4", "link5"], ["link5", "link7"], ["link7", "tool"]]'
    path.write_text(f'[robot]\nmodel = "../robots/arm.xml"\nzones = {zones}\n')
    cfg = load_config(path)
    assert cfg.model_path == str(tmp_path / "robots" / "arm.xml")
    robot = cfg.robot()
    assert robot.n == 7 and float(robot.tau_max[0]) == 87.0
    assert cfg.task(robot).ready is None  # mid-range for a model file
    assert cfg.sim(robot).safety.zones[3] == ("link7", "tool")
    before = cfg.digest()
    (tmp_path / "robots" / "arm.xml").write_text(to_mjcf(panda(tool_length=0.1)))
    assert load_config(path).digest() != before
    # A file the model includes is part of the hash too.
    body = to_mjcf(panda()).split("<worldbody>")[1].split("</worldbody>")[0]
    wrap = "<mujoco><worldbody>{}</worldbody></mujoco>"
    (tmp_path / "robots" / "arm_body.xml").write_text(wrap.format(body))
    head = to_mjcf(panda()).split("<worldbody>")[0]
    tail = to_mjcf(panda()).split("</worldbody>")[1]
    (tmp_path / "robots" / "arm.xml").write_text(
        head + '<include file="arm_body.xml"/>' + tail
    )
    with_include = load_config(path)
    assert with_include.robot().n == 7
    first = with_include.digest()
    moved = body.replace("0.333", "0.334", 1)
    (tmp_path / "robots" / "arm_body.xml").write_text(wrap.format(moved))
    assert load_config(path).digest() != first
    no_zones = cfg_dir / "nozones.toml"
    no_zones.write_text('[robot]\nmodel = "../robots/arm.xml"\n')
    with pytest.raises(ConfigError, match="robot.zones: required for a model file"):
        load_config(no_zones).sim()


def test_study_without_valid_tasks_exits_with_its_error(tmp_path):
    # Valid keys whose tasks all fail the torque limits: the error comes from run_study,
    # after the first chunk has begun compiling in a thread, which must not hold the exit.
    cfg = (
        open("configs/quick.toml").read().replace("payload_bounds = [0.0, 1.0]",
                                                   "payload_bounds = [0.0, 15.0]")
    )
    assert "15.0" in cfg
    path = tmp_path / "heavy.toml"
    path.write_text(cfg)
    out = subprocess.run(
        [sys.executable, "-m", "rssm_jax", "run", str(path), "--out", str(tmp_path / "o")],
        capture_output=True, text=True, timeout=600,
    )
    assert out.returncode == 2, out.stderr[-2000:]
    assert "error: task: no valid task for runs [0, 1]" in out.stderr
    assert "Traceback" not in out.stderr


@pytest.mark.parametrize(
    "sets, message",
    [
        (["sweep.human.speed=[1.0, 9.0]"], r"sweep: human.speed: 9.0 is outside \[0.0, 5.0\]"),
        (["sweep.study.runs=[1, 2]"], r'sweep."study.runs": not sweepable'),
        (['sweep.robot.model=["a.xml"]'], r'sweep."robot.model": not sweepable'),
        (['sweep.task.method=["naive", "regressor"]'], r'sweep."task.method": not sweepable'),
        (["sweep.human.sped=[1.0]"], r'sweep."human.sped": not a config key'),
        (["sweep.human.speed=[1.0, 1.0]"], r'sweep."human.speed": values must be distinct'),
        (["sweep.human.speed=1.0"], r'sweep."human.speed": expected a non-empty list'),
        (['sweep.mode="zip"', "sweep.xi=[0.1]"], r'sweep."xi": not a config key'),
        (['sweep.mode="zip"', "sweep.safety.xi=[0.1]", "sweep.human.speed=[1.0, 1.6]"],
         r'sweep.mode = "zip": the lists need one length'),
        (['sweep.mode="cross"', "sweep.safety.xi=[0.1]"], r"sweep.mode: expected one of"),
        (["human.speed"], r"--set 'human.speed': expected table.key=value"),
        (["human.speed=fast"], r"human.speed: expected a number, got 'fast'"),
        (["stop_time.t_min=0.6"], r"stop_time.t_min: 0.6 must be below stop_time.t_wc"),
    ],
)
def test_sweeps_and_overrides_name_the_bad_key(sets, message):
    with pytest.raises(ConfigError, match=message):
        load_config("configs/quick.toml", sets)


def test_a_swept_task_value_without_room_is_refused_before_anything_runs(tmp_path, capsys):
    out = tmp_path / "o"
    argv = ["run", "configs/quick.toml", "--set", "sweep.task.range_fraction=[1.0, 0.02]",
            "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "sweep point" in err and "task.limit_margin: 0.1 rad leaves no room" in err, err
    assert not out.exists()


def test_a_sweep_crosses_or_zips_its_axes_and_overrides_replace_keys():
    sets = ["sweep.safety.reaction_time=[0.005, 0.01]", "sweep.human.speed=[1.3, 1.6]"]
    cfg = load_config("configs/quick.toml", [*sets, "human.turn_s=2.1"])
    assert cfg.axes == ("safety.reaction_time", "human.speed")
    assert cfg.points() == [
        {"safety.reaction_time": 0.005, "human.speed": 1.3},
        {"safety.reaction_time": 0.005, "human.speed": 1.6},
        {"safety.reaction_time": 0.01, "human.speed": 1.3},
        {"safety.reaction_time": 0.01, "human.speed": 1.6},
    ]
    one = cfg.variant(cfg.points()[2])
    assert one.axes == () and one["safety"]["reaction_time"] == 0.01
    assert one["human"]["turn_s"] == 2.1 and one["study"]["runs"] == 2
    zipped = load_config("configs/quick.toml", [*sets, 'sweep.mode="zip"'])
    assert [tuple(p.values()) for p in zipped.points()] == [(0.005, 1.3), (0.01, 1.6)]
    assert zipped.digest() != cfg.digest() != load_config("configs/quick.toml").digest()
    # show pins a point with --set; a value off the axis, or an axis left free, is refused.
    assert cfg.pinned(["human.speed=1.6", "safety.reaction_time=0.01"]) == cfg.points()[3]
    for pins in (["human.speed=1.6"], ["human.speed=1.5", "safety.reaction_time=0.01"]):
        with pytest.raises(ConfigError, match="pin every swept key to one of its values"):
            cfg.pinned(pins)
    # A point whose keys do not go together is named.
    with pytest.raises(ConfigError, match="sweep point .*stop_time.t_wc = 0.004"):
        load_config("configs/quick.toml", ["sweep.stop_time.t_wc=[0.5, 0.004]"])


def test_a_one_at_a_time_sweep_starts_from_the_baseline():
    cfg = load_config("configs/quick.toml", [
        'sweep.mode="one_at_a_time"', "sweep.safety.xi=[0.0, 0.01, 0.03]",
        "sweep.human.origin=[[0.5, 0.0], [0.6, 0.0]]"])
    base = {"safety.xi": 0.01, "human.origin": (0.5, 0.0)}
    assert cfg.points() == [
        base,
        dict(base, **{"safety.xi": 0.0}),
        dict(base, **{"safety.xi": 0.03}),
        dict(base, **{"human.origin": (0.6, 0.0)}),
    ]

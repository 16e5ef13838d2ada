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


@pytest.mark.parametrize(
    "toml, message",
    [
        ("[study]\npayload_bounds = [0.0, -0.5]", r"study.payload_bounds: -0.5 is outside \[0.0"),
        ("[study]\nruns = 0", r"study.runs: 0 is outside \[1, 100000\]"),
        ("[uncertainty]\nmass = -0.05", r"uncertainty.mass: -0.05 is outside \[0.0, 1.0\]"),
        ('[human]\nspeed = "fast"', r"human.speed: expected a number, got 'fast'"),
        ("[humans]\nspeed = 1.0", r"\[humans\]: unknown table"),
        ('[study]\nrobot = "ur5"', r"study.robot: expected one of \['panda'\]"),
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
    monkeypatch.setenv("RSSM_JAX_CACHE", "")  # leave this process's jax config alone
    out = tmp_path / "out"
    args = ["robustness", "configs/quick.toml", "--robots", str(robots), "--out", str(out)]
    assert main(args) == 2
    assert f"error: --robots: {robots} is outside [1, 100000]" in capsys.readouterr().err
    assert not out.exists()


def test_keys_that_cannot_work_together_are_a_config_error():
    cfg = parse_config({"safety": {"v_h": 1.0}})  # each key in range
    with pytest.raises(ConfigError, match="safety.v_h"):
        cfg.sim()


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

"""A study run by a job of 2 local CPU processes (JAX's distributed runtime over loopback)
against the same study in one process, its resumption, and the jobs it refuses."""

import json
import os
import re
import socket
import subprocess
import sys

import pytest

from rssm_jax.config import ConfigError, load_config
from rssm_jax.study import run_study


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _job(out, sets=((), ())):
    """Runs configs/quick.toml as 2 processes of one CPU device each; (return codes, logs)."""
    env = dict(os.environ, JAX_PLATFORMS="cpu",
               XLA_FLAGS="--xla_force_host_platform_device_count=1")
    port = _port()
    procs = [
        subprocess.Popen(
            [sys.executable, "-m", "rssm_jax", "run", "configs/quick.toml", "--out", str(out),
             "--coordinator", f"127.0.0.1:{port}", "--num-processes", "2", "--process-id",
             str(i), *(a for s in sets[i] for a in ("--set", s))],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        for i in range(2)
    ]
    logs = [p.communicate(timeout=600)[0] for p in procs]
    return [p.returncode for p in procs], logs


def test_two_processes_give_one_process_rows_and_resume(tmp_path):
    cfg = load_config("configs/quick.toml")
    run_study(cfg, str(tmp_path / "one"))
    one = (tmp_path / "one" / "runs.csv").read_bytes()
    codes, logs = _job(tmp_path / "two")
    assert codes == [0, 0], logs[0][-3000:] + logs[1][-3000:]
    assert (tmp_path / "two" / "runs.csv").read_bytes() == one
    prov = json.loads((tmp_path / "two" / "provenance.json").read_text())
    assert prov["processes"] == 2 and prov["config_sha256"] == cfg.digest()
    # Interrupted after process 0 had finished its share (lanes 0 and 2 of 4), before the
    # chunk file: the restarted job resumes process 0's lanes and simulates process 1's.
    chunk = tmp_path / "two" / "chunks" / "chunk_0000.json"
    rows = json.loads(chunk.read_text())["rows"]
    chunk.unlink()
    (tmp_path / "two" / "runs.csv").unlink()
    (tmp_path / "two" / "chunks" / "chunk_0000.partial.p0of2.json").write_text(json.dumps(
        dict(config_sha256=cfg.digest(), rows={"0": rows[0], "2": rows[2]})))
    codes, logs = _job(tmp_path / "two")
    assert codes == [0, 0], logs[0][-3000:] + logs[1][-3000:]
    assert "2 lanes resumed" in logs[0] and "lanes resumed" not in logs[1]
    assert (tmp_path / "two" / "runs.csv").read_bytes() == one
    assert sorted(p.name for p in (tmp_path / "two" / "chunks").iterdir()) == ["chunk_0000.json"]


def test_a_job_of_another_size_or_config_is_refused(tmp_path):
    out = tmp_path / "study"
    (out / "chunks").mkdir(parents=True)
    cfg = load_config("configs/quick.toml")
    (out / "chunks" / "chunk_0000.partial.p1of2.json").write_text(json.dumps(
        dict(config_sha256=cfg.digest(), rows={})))
    with pytest.raises(ConfigError, match="a job of 2 process.*--num-processes 2"):
        run_study(cfg, str(out))
    (out / "chunks" / "chunk_0000.partial.p1of2.json").unlink()
    codes, logs = _job(out, ((), ("human.speed=1.5",)))
    assert codes == [2, 2], logs
    assert all("the processes run different configs" in log for log in logs), logs


@pytest.mark.parametrize("flags, message", [
    (["--process-id", "1"], "--process-id 1: needs --num-processes"),
    (["--num-processes", "2"], "--process-id: required with --num-processes 2"),
    (["--num-processes", "2", "--process-id", "2"], r"in \[0, 1\]; got 2"),
    (["--num-processes", "2", "--process-id", "1"], "--coordinator: required"),
    (["--num-processes", "0", "--process-id", "0"], r"--num-processes: 0 is outside \[1, 4096\]"),
    (["--distributed", "--num-processes", "2"], "--distributed: JAX finds the job itself"),
])
def test_job_flags_are_checked(flags, message, capsys):
    from rssm_jax.cli import main

    assert main(["run", "configs/quick.toml", *flags]) == 2
    err = capsys.readouterr().err
    assert re.search(message, err), err

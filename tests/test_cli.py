"""The command line's own behaviour (its studies are tested in test_study.py)."""

import jax
import pytest

from rssm_jax import cli


def test_a_client_that_fails_to_start_stops_the_run(monkeypatch, tmp_path):
    # The clients start in a thread beside the study's imports; jax would then serve
    # the platforms that started before a failing one, so the failure must stop the run
    # rather than let it go on (on a GPU host: on the CPU).
    def fail():
        raise RuntimeError("the CUDA client did not start")

    monkeypatch.setattr(jax, "devices", fail)
    with pytest.raises(RuntimeError, match="the CUDA client did not start"):
        cli.main(["run", "configs/quick.toml", "--out", str(tmp_path / "o")])
    assert not (tmp_path / "o").exists()

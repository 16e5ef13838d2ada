"""A study run end to end on the CPU, and its resumption after an interruption."""

import json
import os

import jax
import pandas as pd
import pytest

from rssm_jax.config import load_config
from rssm_jax.study import run_study


@pytest.fixture
def compiled():
    """The names of the functions XLA compiles while the test runs (listened to only
    for the test's duration)."""
    names = []

    def listener(event, secs, fun_name="", **kw):
        if event == "/jax/core/compile/backend_compile_duration":
            names.append(str(fun_name))

    jax.monitoring.register_event_duration_secs_listener(listener)
    yield names
    jax.monitoring.unregister_event_duration_listener(listener)


def test_quick_study_resumes_to_the_same_results(tmp_path, compiled):
    # Both runs in one chunk, streamed through one slot: run 1 starts when run 0 is done.
    cfg = load_config("configs/quick.toml").replace(
        "study", chunk_runs=2, slots=1, payload_bounds=[0.5]
    )
    out = str(tmp_path / "quick")
    programs = ("_run_chunk", "_init_lanes")
    prov = run_study(cfg, out)
    # The chunk's programs compiled ahead, while the tasks were drawn, served the
    # simulation: the study compiled each once (none if an earlier test compiled the
    # same shapes).
    once = lambda: all(sum(f in c for c in compiled) <= 1 for f in programs)
    assert once(), compiled
    first = pd.read_csv(os.path.join(out, "runs.csv"))
    assert len(first) == 2 and first["done"].all()
    for name in (
        "summary.csv",
        "table1.md",
        "table1.tex",
        "provenance.json",
        "fig6.png",
        "fig6.pdf",
    ):
        assert os.path.getsize(os.path.join(out, name)) > 0
    assert prov["config_sha256"] == cfg.digest() and prov["XLA_FLAGS"] is not None
    # An interruption while the chunk ran, after run 0 was done: the chunk's partial file
    # holds run 0's row; the chunk file and the artefacts are gone.
    chunk = os.path.join(out, "chunks", "chunk_0000.json")
    with open(chunk) as fh:
        saved = json.load(fh)
    assert not os.path.exists(chunk.replace(".json", ".partial.json"))
    with open(chunk.replace(".json", ".partial.json"), "w") as fh:
        json.dump(dict(config_sha256=saved["config_sha256"], rows={"0": saved["rows"][0]}), fh)
    os.remove(chunk)
    os.remove(os.path.join(out, "runs.csv"))
    lines = []
    run_study(cfg, out, progress=lines.append)
    assert any("1 lanes resumed" in line for line in lines), lines
    again = pd.read_csv(os.path.join(out, "runs.csv"))
    pd.testing.assert_frame_equal(first, again)
    assert once(), compiled
    # Interrupted after the last run was done, before the chunk file was written: the
    # partial file holds every lane and nothing is simulated or compiled.
    with open(chunk) as fh:
        saved = json.load(fh)
    with open(chunk.replace(".json", ".partial.json"), "w") as fh:
        rows = {str(i): row for i, row in enumerate(saved["rows"])}
        json.dump(dict(config_sha256=saved["config_sha256"], rows=rows), fh)
    os.remove(chunk)
    lines = []
    run_study(cfg, out, progress=lines.append)
    assert any("2 lanes resumed" in line for line in lines), lines
    assert not any("simulated" in line for line in lines), lines
    pd.testing.assert_frame_equal(first, pd.read_csv(os.path.join(out, "runs.csv")))

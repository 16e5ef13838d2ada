"""A study run end to end on the CPU, and its resumption after an interruption."""

import os

import pandas as pd

from rssm_jax.config import load_config
from rssm_jax.study import run_study


def test_quick_study_resumes_to_the_same_results(tmp_path):
    cfg = load_config("configs/quick.toml").replace("study", chunk_runs=1, payload_bounds=[0.5])
    out = str(tmp_path / "quick")
    prov = run_study(cfg, out)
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
    # An interruption after the first chunk: the second chunk and the artefacts are gone.
    os.remove(os.path.join(out, "chunks", "chunk_0001.json"))
    os.remove(os.path.join(out, "runs.csv"))
    lines = []
    run_study(cfg, out, progress=lines.append)
    assert any("resumed" in line for line in lines)
    again = pd.read_csv(os.path.join(out, "runs.csv"))
    pd.testing.assert_frame_equal(first, again)

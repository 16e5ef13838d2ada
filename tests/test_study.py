"""A study run end to end on the CPU, and its resumption after an interruption."""

import datetime
import json
import os
import sys

import numpy as np
import pandas as pd
import pytest

import rssm_jax
from rssm_jax.cli import main
from rssm_jax.config import ConfigError, load_config
from rssm_jax.study import run_study


def test_quick_study_resumes_to_the_same_results(tmp_path, compiled):
    # Both runs in one chunk, streamed through one slot: run 1 starts when run 0 is done.
    cfg = load_config("configs/quick.toml").replace(
        "study", chunk_runs=2, slots=1, payload_bounds=[0.5]
    )
    out = str(tmp_path / "quick")
    programs = ("_run_chunk", "_init_lanes", "_refill")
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
    assert prov["config_sha256"] == cfg.digest()
    with open(os.path.join(out, "provenance.json")) as fh:
        assert json.load(fh) == json.loads(json.dumps(prov))
    # The flags the tests run under (conftest's configure_cpu), the version and the call.
    assert prov["XLA_FLAGS"] == os.environ["XLA_FLAGS"]
    assert "--xla_force_host_platform_device_count" in prov["XLA_FLAGS"]
    assert prov["rssm_jax"] == rssm_jax.__version__ and prov["argv"] == sys.argv
    written = datetime.datetime.fromisoformat(prov["utc"])
    age = datetime.datetime.now(datetime.UTC) - written
    assert written.tzinfo is not None and datetime.timedelta(0) <= age < datetime.timedelta(hours=1)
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


def test_a_robot_from_a_model_file_runs_end_to_end(tmp_path):
    """The UR5e of robots/ur5e.urdf through the whole study: six joints, its four zones,
    its torque limits in the ratios, and no paper rows beside a robot that is not the
    paper's."""
    cfg = load_config("configs/ur5e_quick.toml").replace("study", runs=1, payload_bounds=[0.5])
    out = str(tmp_path / "ur5e")
    prov = run_study(cfg, out)
    runs = pd.read_csv(os.path.join(out, "runs.csv"))
    assert len(runs) == 1 and bool(runs["done"].iloc[0])
    assert [c for c in runs.columns if c.startswith("r_sz_")] == [f"r_sz_{k}" for k in range(1, 5)]
    ratios = [c for c in runs.columns if c.startswith("max_ratio_")]
    assert len(ratios) == 6 and 0.0 < runs[ratios].to_numpy().max() <= 1.0
    assert 0.005 <= runs["ts_ms"].iloc[0] / 1000 <= 0.5  # inside [t_min, t_wc]
    table = open(os.path.join(out, "table1.md")).read()
    assert "(ours)" in table and "(paper)" not in table
    assert prov["robot_model"] == "../robots/ur5e.urdf"
    # The same run replayed alone by the CLI reproduces its row, and leaves an animation
    # and the trace of its checks beside it.
    gif = tmp_path / "show" / "run0.gif"
    argv = ["show", "configs/ur5e_quick.toml", "--bound", "0.5", "--run", "0", "--results", out,
            "--out", str(gif), "--every", "100"]
    cfg_file = tmp_path / "ur5e_1run.toml"
    text = open("configs/ur5e_quick.toml").read()
    cfg_file.write_text(text.replace("runs = 2", "runs = 1").replace("[0.0, 1.0]", "[0.5]")
                        .replace("../robots/", os.path.abspath("robots") + "/"))
    argv[1] = str(cfg_file)
    assert main(argv) == 0
    trace = np.load(tmp_path / "show" / "run0.npz")
    C = trace["t"].size
    assert trace["q"].shape == (C, 6) and trace["radii"].shape == (C, 4)
    assert trace["plant_q"].shape == (5 * C, 6) and trace["human_a"].shape == (C, 6, 3)
    assert float(trace["row_t_time_s"]) == runs["t_time_s"].iloc[0]
    assert gif.stat().st_size > 10_000


def test_a_sweep_in_one_batch_matches_each_point_run_alone(tmp_path):
    """Two sweep points that differ in a human, safety, supervisor and stop-time key each
    (per-lane values of one program) give the rows of the point run as its own study:
    integers and flags equal, floats within 1e-9 (the first point, off the defaults in
    every swept key; the second has the defaults in them)."""
    cfg = load_config("configs/quick.toml", [
        "study.payload_bounds=[1.0]", "human.turn_s=2.1", 'sweep.mode="zip"',
        "sweep.human.speed=[1.3, 1.6]", "sweep.human.origin=[[0.5, 0.1], [0.5, 0.0]]",
        "sweep.safety.reaction_time=[0.02, 0.005]", "sweep.safety.restart_hysteresis=[0.08, 0.05]",
        "sweep.stop_time.w1=[0.3, 0.1]",
    ])
    points = cfg.points()
    assert len(points) == 2 and points[0]["human.origin"] == (0.5, 0.1)
    prov = run_study(cfg, str(tmp_path / "sweep"))
    assert prov["sweep"]["batches"] == 1 and prov["sweep"]["variants"] == 2
    assert set(prov["sweep"]["lane_fields"][0]) == {
        "human.speed", "human.origin", "safety.t_r", "supervisor.hysteresis", "stop_time.w1"}
    runs = pd.read_csv(tmp_path / "sweep" / "runs.csv")
    assert list(runs.columns[:7]) == [*cfg.axes, "payload_bound_kg", "run"]
    summary = pd.read_csv(tmp_path / "sweep" / "summary.csv")
    assert len(summary) == 2 and list(summary.columns[:6]) == [*cfg.axes, "payload_bound_kg"]
    assert (tmp_path / "sweep" / "sweep.png").stat().st_size > 10_000
    for i, point in enumerate(points[:1]):
        alone = run_study(cfg.variant(point), str(tmp_path / f"alone_{i}"))
        assert "sweep" not in alone
        mine = runs[runs["human.speed"] == point["human.speed"]].drop(columns=list(cfg.axes))
        ref = pd.read_csv(tmp_path / f"alone_{i}" / "runs.csv")
        assert len(mine) == len(ref) == 2
        for col in ref.columns:
            a, b = mine[col].to_numpy(), ref[col].to_numpy()
            if b.dtype.kind == "f":
                np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9, err_msg=col)
            else:
                assert np.array_equal(a, b), col
    # The two points differ: the slower, nearer human and the longer reaction time show.
    assert not np.allclose(runs["ts_ms"][:2], runs["ts_ms"][2:])


def test_a_folder_of_another_config_is_refused_unless_forced(tmp_path):
    out = tmp_path / "study"
    (out / "chunks").mkdir(parents=True)
    (out / "chunks" / "chunk_0000.json").write_text(json.dumps({"config_sha256": "x"}))
    cfg = load_config("configs/quick.toml")
    with pytest.raises(ConfigError, match="holds the results of another config.*--force"):
        run_study(cfg, str(out))
    (out / "chunks" / "chunk_0000.json").unlink()
    other = load_config("configs/quick.toml", ["human.speed=1.5"])
    (out / "provenance.json").write_text(json.dumps({"config": json.loads(json.dumps(
        other.values))}))
    with pytest.raises(ConfigError, match="differs in human.speed"):
        run_study(cfg, str(out))
    # A provenance of an older schema (a key gone, keys added since) is the same config.
    old = json.loads(json.dumps(cfg.values))
    old["study"]["robot"] = "panda"
    del old["human"]["origin"]
    (out / "provenance.json").write_text(json.dumps({"config": old}))
    from rssm_jax.study import _claim

    _claim(str(out), cfg, force=False)
    (out / "chunks" / "chunk_0000.json").write_text(json.dumps({"config_sha256": "x"}))
    (out / "chunks" / "chunk_0001.json").write_text("not json")
    (out / "chunks" / ".tmp_abc").write_text("a write cut short")
    with pytest.raises(ConfigError, match="chunk_0000.json is another config's chunk"):
        _claim(str(out), cfg, force=False)
    _claim(str(out), cfg, force=True)
    assert sorted(p.name for p in (out / "chunks").iterdir()) == [".tmp_abc"]
    assert not (out / "provenance.json").exists()
    # This config's own chunk makes the folder its own, whatever provenance lies beside it
    # (a forced run cut short resumes).
    (out / "chunks" / "chunk_0000.json").write_text(json.dumps({"config_sha256": cfg.digest()}))
    (out / "provenance.json").write_text(json.dumps({"config": json.loads(json.dumps(
        other.values))}))
    _claim(str(out), cfg, force=False)


def test_sweep_batches_split_by_program_and_planning():
    """One axis of numbers is one batch of lane values; a stop-time grid or a planning
    model of its own is a batch of its own."""
    from rssm_jax.study import _lane_groups

    cfg = load_config("configs/quick.toml", [
        "sweep.safety.xi=[0.01, 0.02]", "sweep.stop_time.grid=[8, 6]",
        'sweep.study.planning=["ia_rnea", "nominal"]'])
    robot = cfg.robot()
    groups = _lane_groups([cfg.variant(p) for p in cfg.points()], robot)
    assert sorted(idx for _, idx, _ in groups) == [[0, 4], [1, 5], [2, 6], [3, 7]]
    assert all(set(lane) == {"safety.xi"} for _, _, lane in groups)
    one = load_config("configs/quick.toml", ["sweep.safety.xi=[0.01, 0.02]"])
    ((base, idx, lane),) = _lane_groups([one.variant(p) for p in one.points()], robot)
    assert idx == [0, 1] and lane["safety.xi"].tolist() == [0.01, 0.02]


def test_a_sweep_over_the_task_box_draws_each_points_tasks():
    """A swept [task] key gives each value tasks of its own from the same keys (the
    baseline's those of the config alone), and every point one batch; a swept method
    verifies the tasks with each method."""
    from rssm_jax.study import _task_configs, _tasks, sweep_batches, tasks_of

    cfg = load_config("configs/quick.toml", ["sweep.task.range_fraction=[1.0, 0.5]"])
    robot = cfg.robot()
    (full, half), keys = _tasks(cfg, robot, 2)
    alone = load_config("configs/quick.toml")
    np.testing.assert_array_equal(full.waypoints, tasks_of(alone, robot, keys).waypoints)
    mid, span = 0.5 * (robot.q_lo + robot.q_hi), 0.25 * (robot.q_hi - robot.q_lo)
    w = np.asarray(half.waypoints[:, 1:])
    assert np.all(w >= np.asarray(mid - span)) and np.all(w <= np.asarray(mid + span))
    assert not np.allclose(w, np.asarray(full.waypoints[:, 1:]))
    ((_, inputs),) = sweep_batches(cfg, robot)
    np.testing.assert_array_equal(inputs.path.waypoints[4:6], half.waypoints)
    both = load_config("configs/quick.toml", ['sweep.stop_time.method=["regressor", "naive"]'])
    assert {t.method for t in _task_configs(both, robot)} == {("regressor", "naive")}


def test_a_one_axis_sweep_summarises_per_point():
    from rssm_jax.study import _per_point, summarise, table1_markdown

    rows = [dict({"human.speed": v}, payload_bound_kg=b, run=r, ts_ms=40.0 + v + b, r_sz_1=0.2,
                 t_time_s=12.0, r_stops=3, max_ratio_1=0.5, done=True)
            for v in (1.0, 1.6) for b in (0.0, 1.5) for r in range(2)]
    df = pd.DataFrame(rows)
    summary = summarise(df, ["human.speed"])
    subs = list(_per_point(summary, ["human.speed"], [{"human.speed": 1.0}, {"human.speed": 1.6}]))
    assert [list(s.index) for _, s in subs] == [[0.0, 1.5], [0.0, 1.5]]
    assert subs[1][1].loc[1.5, "ts_ms"] == 43.1
    assert "| t_s [ms] (ours) | 41.0 | 42.5 |" in table1_markdown(subs[0][1], paper=False)


def test_a_one_at_a_time_table_is_against_its_baseline(tmp_path):
    from rssm_jax.plots import sensitivity_table, sensitivity_tornado

    axes = ["safety.xi", "human.origin"]
    points = [(0.01, "[0.5, 0.0]"), (0.0, "[0.5, 0.0]"), (0.01, "[0.6, 0.0]")]
    rows = [dict(zip(axes, p, strict=True), payload_bound_kg=b, run=r,
                 ts_ms=40.0 + 10 * b + 100 * p[0] + r, r_sz_1=0.2, t_time_s=12.0 + b,
                 r_stops=3 + (p[1] == "[0.6, 0.0]"), done=True)
            for p in points for b in (0.0, 1.5) for r in range(2)]
    table = sensitivity_table(pd.DataFrame(rows), axes,
                              {"safety.xi": 0.01, "human.origin": "[0.5, 0.0]"})
    assert list(table["axis"]) == ["(baseline)", "safety.xi", "human.origin"]
    assert table["ts_ms"][0] == 41.5 and table["ts_ms_rise"][0] == 15.0
    assert table["d_ts_ms"].tolist() == [0.0, -1.0, 0.0]
    assert table["d_r_stops"].tolist() == [0.0, 0.0, 1.0]
    assert table["d_t_time_s_rise"].abs().max() == 0.0
    # Paired by run: xi = 0 lowers each run's t_s by exactly 1 ms, so the changes have no
    # spread, though the two runs' t_s differ.
    assert table["d_ts_ms_se"].tolist() == [0.0, 0.0, 0.0]
    # The baseline's run 0 at 0 kg, 2 ms up: the changes at 0 kg become -3 and -1 ms, those
    # of the rise +2 and 0 ms.
    rows[0]["ts_ms"] += 2.0
    table = sensitivity_table(pd.DataFrame(rows), axes,
                              {"safety.xi": 0.01, "human.origin": "[0.5, 0.0]"})
    assert table["d_ts_ms_se"][1] == pytest.approx(np.std([-3.0, -1.0], ddof=1) / np.sqrt(2))
    assert table["d_ts_ms_rise_se"][1] == pytest.approx(1.0)
    (png, _) = sensitivity_tornado(table, str(tmp_path / "tornado"))
    assert os.path.getsize(png) > 10_000


def test_robustness_counts_violations_four_ways(tmp_path):
    """Fig. 5's study on one short run: by run and by (run, robot) pair, executed and
    reference; a pair's rate never exceeds its run's, and a run counts as violated exactly
    when one of its robots does."""
    from rssm_jax.study import run_robustness

    cfg = load_config("configs/quick.toml").replace("study", runs=1, payload_bounds=[1.0])
    out = str(tmp_path / "robustness")
    run_robustness(cfg, out, robots=3)
    runs = pd.read_csv(os.path.join(out, "runs.csv"))
    summary = pd.read_csv(os.path.join(out, "summary.csv"), index_col=0)
    assert list(runs["case"]) == ["ia_rnea", "nominal"]
    for view in ("", "_reference"):
        assert ((runs[f"robots_violated{view}"] > 0) == runs[f"violated{view}"]).all()
        rate, pairs = summary[f"violation_rate{view}"], summary[f"pair_violation_rate{view}"]
        assert ((0 <= pairs) & (pairs <= rate) & (rate <= 1)).all()
    # The nominal planner ignores the payload: its stops overrun the limits.
    assert summary.loc["nominal", "violation_rate"] == 1.0
    assert summary.loc["ia_rnea", "violation_rate"] == 0.0
    assert (summary["max_feedback_ratio"] > 0).all()
    assert os.path.getsize(os.path.join(out, "fig5.png")) > 0


def test_results_are_written_with_the_mode_open_gives(tmp_path):
    """A results file is replaced atomically but keeps the mode of a plain open() (0o666
    less the umask), not a temporary file's 0o600."""
    from rssm_jax.study import _atomic_write

    old = os.umask(0o022)
    try:
        _atomic_write(str(tmp_path / "a" / "runs.csv"), "x\n")
        with open(tmp_path / "plain", "w") as fh:
            fh.write("x\n")
    finally:
        os.umask(old)
    mode = lambda p: (tmp_path / p).stat().st_mode & 0o777
    assert mode("a/runs.csv") == mode("plain") == 0o644
    assert os.listdir(tmp_path / "a") == ["runs.csv"]

"""Fig. 3 and Fig. 4 on small synthetic arrays: the files are written."""

import os

import numpy as np

from rssm_jax.plots import fig3_frames, fig4_joint1


def test_fig3_frames_writes_png_and_pdf(tmp_path):
    F, K, H = 4, 4, 6
    rng = np.random.default_rng(0)
    a = rng.uniform(-0.5, 0.5, (F, K, 3))
    b = a + rng.uniform(-0.2, 0.2, (F, K, 3))
    b[0, 0] = a[0, 0]  # a zero-length zone
    ha = rng.uniform(-1.0, 1.0, (F, H, 3)) + np.array([0.5, 0.0, 0.0])
    hb = ha + rng.uniform(-0.3, 0.3, (F, H, 3))
    out = fig3_frames(
        [1.0, 1.2, 1.4, 1.6],
        [0, 1, 2, 3],
        a,
        b,
        np.full((F, K), 0.18),
        0.08,
        ha,
        hb,
        np.full(H, 0.1),
        str(tmp_path / "fig3"),
        ncols=3,
    )
    assert out == [str(tmp_path / "fig3.png"), str(tmp_path / "fig3.pdf")]
    assert all(os.path.getsize(p) > 0 for p in out)


def test_fig4_joint1_writes_png_and_pdf(tmp_path):
    t = np.arange(0.0, 2.0, 0.005)
    mode = np.zeros(t.size, int)
    mode[(t >= 0.5) & (t < 0.55)] = 1
    mode[(t >= 0.55) & (t < 0.9)] = 2
    mode[(t >= 0.9) & (t < 1.2)] = 3
    mode[t >= 1.9] = 4
    tp = np.arange(0.0, 2.0, 0.001)
    q = np.sin(tp)
    tau = 10 * np.cos(tp)
    out = fig4_joint1(
        t,
        mode,
        np.sin(t),
        np.cos(t),
        tp,
        q,
        np.cos(tp),
        tau,
        tau - 1.0,
        tau + 1.0,
        str(tmp_path / "sub" / "fig4"),
        tau_max=87.0,
        targets=[1.0],
    )
    assert all(os.path.getsize(p) > 0 for p in out)
    # Without stops: no zoom row.
    out = fig4_joint1(
        t, np.zeros(t.size, int), t, t, tp, tp, tp, tp, tp - 1, tp + 1, str(tmp_path / "f")
    )
    assert all(os.path.getsize(p) > 0 for p in out)

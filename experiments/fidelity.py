"""How far a Table 1 is from the paper's, column by column.

python experiments/fidelity.py results/table1_paper [results/table1 ...]

For each results folder (a study at the paper's seven payload bounds, ``summary.csv``)
prints, per metric (t_s, r_sz,1..4, T-TIME, R-STOPS), |ours − paper| / paper (%) at
every bound, and the rise from the first bound to the last, ours and the paper's (%),
with their difference in percentage points. Then where T-TIME's time goes: the share
of a run the robot stands (T-TIME − t_n, over T-TIME, t_n the nominal path's duration),
the time lost per stop, the stops per simulated second, and how many runs take as long
as the paper's mean T-TIME; the paper's columns imply the same quantities from its means.
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np
import pandas as pd

from rssm_jax.study import PAPER_BOUNDS, PAPER_TABLE1

NAMES = dict(ts_ms="t_s", r_sz_1="r_sz,1", r_sz_2="r_sz,2", r_sz_3="r_sz,3", r_sz_4="r_sz,4",
             t_time_s="T-TIME", r_stops="R-STOPS")


def _paper_bounds(bounds) -> np.ndarray:
    """The payload bounds (kg), which must be the paper's seven."""
    bounds = np.asarray(bounds, float)
    if bounds.shape != (len(PAPER_BOUNDS),) or not np.allclose(bounds, PAPER_BOUNDS):
        raise SystemExit(f"payload bounds {bounds.tolist()}: need the paper's {PAPER_BOUNDS}")
    return bounds


def fidelity(summary: pd.DataFrame) -> pd.DataFrame:
    """Rows per metric: |ours − paper| / paper (%) per bound, the rises (%) and their
    difference (points)."""
    bounds = _paper_bounds(summary.index)
    rows = {}
    for key, name in NAMES.items():
        ours, paper = summary[key].to_numpy(), np.asarray(PAPER_TABLE1[key])
        row = {f"{b:.2f}": 100 * abs(o - p) / p for b, o, p in zip(bounds, ours, paper,
                                                                   strict=True)}
        rise_o, rise_p = 100 * (ours[-1] / ours[0] - 1), 100 * (paper[-1] / paper[0] - 1)
        row.update({"rise, ours": rise_o, "rise, paper": rise_p,
                    "rise difference (points)": rise_o - rise_p})
        rows[name] = row
    return pd.DataFrame(rows).T


def standing(runs: pd.DataFrame, t_n: float) -> pd.DataFrame:
    """Rows per bound: the share of T-TIME the robot stands (%), the time lost per stop
    (s) and the stops per second, ours (means over finished runs) and the paper's (from
    its means), and the runs of ours at least as long as the paper's mean T-TIME."""
    done = runs[runs["done"].astype(bool)]
    groups = list(done.groupby("payload_bound_kg"))
    _paper_bounds([b for b, _ in groups])
    rows = {}
    for (b, g), pt, pn in zip(groups, PAPER_TABLE1["t_time_s"], PAPER_TABLE1["r_stops"],
                              strict=True):
        t, n = g["t_time_s"].mean(), g["r_stops"].mean()
        rows[f"{b:.2f}"] = {
            "standing %, ours": 100 * (t - t_n) / t, "standing %, paper": 100 * (pt - t_n) / pt,
            "lost per stop (s), ours": (t - t_n) / n, "lost per stop (s), paper": (pt - t_n) / pn,
            "stops per s, ours": n / t, "stops per s, paper": pn / pt,
            "longest run (s)": g["t_time_s"].max(),
            "runs >= paper's mean": int((g["t_time_s"] >= pt).sum())}
    return pd.DataFrame(rows)


def _markdown(table: pd.DataFrame, corner: str, fmt: str) -> None:
    print(f"| {corner} | " + " | ".join(table.columns) + " |")
    print("|" + " --- |" * (len(table.columns) + 1))
    for name, row in table.iterrows():
        print(f"| {name} | " + " | ".join(fmt.format(v) for v in row) + " |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", nargs="+", help="results folders holding summary.csv")
    args = ap.parse_args(argv)
    for d in args.results:
        summary = pd.read_csv(os.path.join(d, "summary.csv"), index_col="payload_bound_kg")
        print(f"\n## {d}: |ours - paper| / paper (%), rises (%) and their difference (points)\n")
        _markdown(fidelity(summary), "metric", "{:.1f}")
        with open(os.path.join(d, "provenance.json")) as f:
            task = json.load(f)["config"]["task"]
        t_n = task["waypoints"] * task["segment_time"]
        print(f"\n## {d}: the time the robot stands (t_n = {t_n:g} s)\n")
        _markdown(standing(pd.read_csv(os.path.join(d, "runs.csv")), t_n), "bound (kg)", "{:.2f}")


if __name__ == "__main__":
    main()

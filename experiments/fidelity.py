"""How far a Table 1 is from the paper's, column by column.

python experiments/fidelity.py results/table1_paper [results/table1 ...]

For each results folder (a study at the paper's seven payload bounds, ``summary.csv``)
prints, per metric (t_s, r_sz,1..4, T-TIME, R-STOPS), |ours − paper| / paper (%) at
every bound, and the rise from the first bound to the last, ours and the paper's (%),
with their difference in percentage points.
"""

from __future__ import annotations

import argparse
import os

import numpy as np
import pandas as pd

from rssm_jax.study import PAPER_BOUNDS, PAPER_TABLE1

NAMES = dict(ts_ms="t_s", r_sz_1="r_sz,1", r_sz_2="r_sz,2", r_sz_3="r_sz,3", r_sz_4="r_sz,4",
             t_time_s="T-TIME", r_stops="R-STOPS")


def fidelity(summary: pd.DataFrame) -> pd.DataFrame:
    """Rows per metric: |ours − paper| / paper (%) per bound, the rises (%) and their
    difference (points)."""
    bounds = summary.index.to_numpy(float)
    if bounds.shape != (len(PAPER_BOUNDS),) or not np.allclose(bounds, PAPER_BOUNDS):
        raise SystemExit(f"payload bounds {bounds.tolist()}: need the paper's {PAPER_BOUNDS}")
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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", nargs="+", help="results folders holding summary.csv")
    args = ap.parse_args(argv)
    for d in args.results:
        summary = pd.read_csv(os.path.join(d, "summary.csv"), index_col="payload_bound_kg")
        print(f"\n## {d}: |ours - paper| / paper (%), rises (%) and their difference (points)\n")
        table = fidelity(summary)
        print("| metric | " + " | ".join(table.columns) + " |")
        print("|" + " --- |" * (len(table.columns) + 1))
        for name, row in table.iterrows():
            print(f"| {name} | " + " | ".join(f"{v:.1f}" for v in row) + " |")


if __name__ == "__main__":
    main()

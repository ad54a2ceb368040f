"""Two runs of ``stepcast reproduce`` side by side: every planning hit share, and whether it moved
by more than chance (the targets are the same, so the test is McNemar's exact test on the targets
one run hit and the other missed), and which keys of ``metrics.json`` differ.

    python tools/compare_planning.py BEFORE_RESULTS AFTER_RESULTS
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import pandas as pd
from scipy.stats import binomtest

TABLES = ("planning.parquet", "planning-feedback.parquet", "planning-imported.parquet")


def mcnemar(before: pd.Series, after: pd.Series) -> tuple[int, int, float]:
    """Targets hit only before, only after, and the exact two-sided p of that split."""
    only_before = int((before & ~after).sum())
    only_after = int((~before & after).sum())
    n = only_before + only_after
    return only_before, only_after, 1.0 if n == 0 else binomtest(only_before, n, 0.5).pvalue


def differing_keys(a: object, b: object, path: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for key in sorted(set(a) | set(b)):
            if key not in a or key not in b:
                out.append(f"{path}/{key} (only in {'after' if key not in a else 'before'})")
            else:
                out += differing_keys(a[key], b[key], f"{path}/{key}")
        return out
    same_nan = isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)
    return [] if a == b or same_nan else [path]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("before", type=Path)
    parser.add_argument("after", type=Path)
    args = parser.parse_args()
    print(
        "| table | robot | method | hits before | hits after | only before | only after | McNemar p |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name in TABLES:
        if not (args.before / name).exists() or not (args.after / name).exists():
            continue
        key = ["robot", "method", "target"]
        b = pd.read_parquet(args.before / name).set_index(key).sort_index()
        a = pd.read_parquet(args.after / name).set_index(key).sort_index()
        both = b.add_suffix("_before").join(a.add_suffix("_after"), how="inner")
        for (robot, method), rows in both.groupby(level=[0, 1]):
            ob, oa, p = mcnemar(rows["hit_before"], rows["hit_after"])
            print(
                f"| {name} | {robot} | {method} | {int(rows['hit_before'].sum())}/{len(rows)} | "
                f"{int(rows['hit_after'].sum())}/{len(rows)} | {ob} | {oa} | {p:.2f} |"
            )
    before = json.loads((args.before / "metrics.json").read_text())
    after = json.loads((args.after / "metrics.json").read_text())
    keys = differing_keys(before, after)
    print(f"\nmetrics.json: {len(keys)} leaves differ")
    tops: dict[str, int] = {}
    for k in keys:
        top = "/".join(k.split("/")[:3])
        tops[top] = tops.get(top, 0) + 1
    for top, n in sorted(tops.items()):
        print(f"  {top}: {n}")


if __name__ == "__main__":
    main()

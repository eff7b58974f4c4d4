"""Merge the CSVs of several ``scripts/ab_switches.py`` runs (same config, seeds and settings; for
example variants split over commands, or fallers screened over a shorter run) into one table.

    python scripts/ab_merge.py --out docs/results/ab_departures_200s A.csv B.csv ...

Each input's own Markdown (A.md beside A.csv) supplies its command line, listed above the table;
rows come in the order of ab_switches' VARIANTS.
A variant in several inputs takes its rows from the last of them, and the table says so (for a
variant whose definition changed between runs).
"""

from __future__ import annotations

import argparse
import csv
import os
import sys

from mjx_walk import atomic

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import ab_switches  # noqa: E402


def _value(v: str):
    if v in ("True", "False"):
        return v == "True"
    if v == "":
        return float("nan")
    for kind in (int, float):  # integers (seed, walker, steps) stay integers in the merged CSV
        try:
            return kind(v)
        except ValueError:
            pass
    return v


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv", nargs="+")
    ap.add_argument("--out", required=True, help="output prefix: PREFIX.csv and PREFIX.md")
    a = ap.parse_args(argv)
    rows, names, owner, heads, notes = [], [], {}, [], []
    for path in a.csv:
        with open(path, newline="") as f:
            got = [{k: _value(v) for k, v in r.items()} for r in csv.DictReader(f)]
        for name in dict.fromkeys(r["variant"] for r in got):
            if name in owner:  # the later input's rows replace the earlier one's
                notes.append(f"`{name}`: the rows of {os.path.basename(path)}, not those of "
                             f"{os.path.basename(owner[name])}")
                rows = [r for r in rows if r["variant"] != name]
            else:
                names.append(name)
            owner[name] = path
        rows += got
        md = os.path.splitext(path)[0] + ".md"
        heads.append(f"{os.path.basename(path)}: " + (open(md).read().split("\n", 1)[0] if os.path.exists(md) else ""))
    # the table of ab_switches, one section per input's command line above it
    order = list(ab_switches.VARIANTS)  # the table in the order of ab_switches' variants
    names.sort(key=lambda n: order.index(n) if n in order else len(order))
    text = ab_switches.markdown(rows, names, ["Merged from:", ""] + [f"- {h}" for h in heads]
                                + ([""] + [f"- {n}" for n in notes] if notes else []) + [""])
    atomic.write_table_atomic(a.out, rows, text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())

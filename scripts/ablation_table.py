#!/usr/bin/env python3
"""The ablation's table (docs/training.md) from each row's `ecodrive eval` summary.

Usage: scripts/ablation_table.py runs/ablation/*/eval/summary.md
Prints one markdown row per summary: the HRL's runs and safety, its mean energy and time
entry to exit (the paper's measure) and to the limit (each trip plus its exit debt), its
mean exit speed, and the paper-style averages to the limit (mean of the six per-C
improvements) against IDM and Graph.
"""
import pathlib
import sys


def cells(line):
    return [c.strip() for c in line.strip().strip("|").split("|")]


def row(path):
    text = pathlib.Path(path).read_text().splitlines()
    hrl = next(cells(l) for l in text if l.startswith("| HRL |"))
    # Safety table: Method, Runs, Completed, Collisions, Red, Stops, Lane changes, Energy,
    # Regen, Time, Exit speed, Energy to limit, Time to limit.
    # The last averages table is the one to the limit: C, E Graph/IDM, E HRL/IDM,
    # E HRL/Graph, T Graph/IDM, T HRL/IDM, T HRL/Graph.
    avg = [cells(l) for l in text if l.startswith("| Avg. |")][-1]
    name = pathlib.Path(path).parent.parent.name
    return (f"| {name} | {hrl[1]} | {hrl[3]} / {hrl[4]} | {hrl[7]} | {hrl[9]} | {hrl[10]} | "
            f"{hrl[11]} | {hrl[12]} | {avg[2]} | {avg[3]} | {avg[5]} | {avg[6]} | {hrl[6]} |")


print("| row | runs | collisions / red entries | energy (kJ) | time (s) | exit (km/h) "
      "| energy to limit (kJ) | time to limit (s) | vs IDM | vs Graph | time vs IDM "
      "| time vs Graph | lane changes/run |")
print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
for p in sys.argv[1:]:
    print(row(p))

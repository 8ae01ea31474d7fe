#!/usr/bin/env python3
"""The ablation's table (docs/training.md) from each row's `ecodrive eval` summary.

Usage: scripts/ablation_table.py runs/ablation/*/eval/summary.md
Prints one markdown row per summary: the HRL's runs, safety, mean energy and time, and the
paper-style averages (mean of the six per-C improvements) against IDM and Graph.
"""
import pathlib
import sys


def cells(line):
    return [c.strip() for c in line.strip().strip("|").split("|")]


def row(path):
    text = pathlib.Path(path).read_text().splitlines()
    hrl = next(cells(l) for l in text if l.startswith("| HRL |"))
    avg = next(cells(l) for l in text if l.startswith("| Avg. |"))
    # Safety table: Method, Runs, Completed, Collisions, Red, Stops, Lane changes, Energy, Regen, Time.
    # Averages table: C, E Graph/IDM, (p), E HRL/IDM, (p), E HRL/Graph, (p), T Graph/IDM, (p),
    # T HRL/IDM, (p), T HRL/Graph, (p).
    name = pathlib.Path(path).parent.parent.name
    return (f"| {name} | {hrl[1]} | {hrl[3]} / {hrl[4]} | {hrl[7]} | {hrl[9]} | "
            f"{avg[3]} | {avg[5]} | {avg[9]} | {avg[11]} | {hrl[6]} |")


print("| row | runs | collisions / red entries | energy (kJ) | time (s) | energy vs IDM "
      "| energy vs Graph | time vs IDM | time vs Graph | lane changes/run |")
print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
for p in sys.argv[1:]:
    print(row(p))

#!/usr/bin/env python3
"""The ablation's table (docs/training.md) from each row's `ecodrive eval` summary.

Usage: scripts/ablation_table.py [--front docs/training/front.csv] runs/ablation/*/eval/summary.md
Prints one markdown row per summary: the HRL's runs and safety, its mean energy and time
entry to exit (the paper's measure) and to the limit (each trip plus its exit debt), its
mean exit speed, and the paper-style averages to the limit (mean of the six per-C
improvements) against IDM and Graph. With `--front` (an `ecodrive front` table of the same
runs, to the limit) two more columns place the row on the front: GBTPA's curve at the row's
time to the limit and how far below it the row lies, and the share of the oracle's saving
over IDM it reaches, (IDM - row) / (IDM - oracle at that time); both curves interpolated
linearly between their price points, blank outside them.
"""
import csv
import pathlib
import sys


def cells(line):
    return [c.strip() for c in line.strip().strip("|").split("|")]


def curve(points, family):
    """(time, energy) of a family's price points, fastest first."""
    return sorted((float(p["travel_time_s"]), float(p["energy_kj"]))
                  for p in points if p["family"] == family)


def at(curve_points, time):
    """The curve's energy at `time`, or None outside its times."""
    for (t0, e0), (t1, e1) in zip(curve_points, curve_points[1:]):
        if t0 <= time <= t1:
            return e0 + (e1 - e0) * (time - t0) / (t1 - t0)
    return None


def placed(front, energy, time):
    graph = at(curve(front, "Graph"), time)
    oracle = at(curve(front, "Oracle"), time)
    idm = float(next(p for p in front if p["family"] == "IDM")["energy_kj"])
    below = "" if graph is None else (
        f"{graph:.1f} ({abs(graph - energy):.1f} {'below' if energy <= graph else 'above'})")
    share = "" if oracle is None else f"{(idm - energy) / (idm - oracle):.0%}"
    return f" {below} | {share} |"


def row(path, front):
    text = pathlib.Path(path).read_text().splitlines()
    hrl = next(cells(l) for l in text if l.startswith("| HRL |"))
    # Safety table: Method, Runs, Completed, Collisions, Red, Stops, Lane changes, Energy,
    # Regen, Time, Exit speed, Energy to limit, Time to limit.
    # The last averages table is the one to the limit: C, E Graph/IDM, E HRL/IDM,
    # E HRL/Graph, T Graph/IDM, T HRL/IDM, T HRL/Graph.
    avg = [cells(l) for l in text if l.startswith("| Avg. |")][-1]
    name = pathlib.Path(path).parent.parent.name
    return (f"| {name} | {hrl[1]} | {hrl[3]} / {hrl[4]} | {hrl[7]} | {hrl[9]} | {hrl[10]} | "
            f"{hrl[11]} | {hrl[12]} | {avg[2]} | {avg[3]} | {avg[5]} | {avg[6]} | {hrl[6]} |"
            + (placed(front, float(hrl[11]), float(hrl[12])) if front else ""))


args = sys.argv[1:]
front = None
if args[:1] == ["--front"]:
    with open(args[1], newline="") as f:
        front = list(csv.DictReader(f))
    args = args[2:]
extra = " GBTPA's curve at that time (kJ) | oracle's saving reached |" if front else ""
print("| row | runs | collisions / red entries | energy (kJ) | time (s) | exit (km/h) "
      "| energy to limit (kJ) | time to limit (s) | vs IDM | vs Graph | time vs IDM "
      "| time vs Graph | lane changes/run |" + extra)
print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|" + ("---:|---:|" if front else ""))
for p in args:
    print(row(p, front))

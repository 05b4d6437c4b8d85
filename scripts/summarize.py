#!/usr/bin/env python3
"""Summarise run directories (metrics.csv) into a markdown table: final and best average
reward per step, area under the reward curve (mean over evaluations), last average Q.
Usage: scripts/summarize.py RUN_DIR [RUN_DIR ...]"""
import csv
import os
import sys


def summarize(run):
    with open(os.path.join(run, "metrics.csv")) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise SystemExit(f"{run}: metrics.csv has no rows")
    r = [float(x["avg_reward"]) for x in rows]
    return {
        "run": os.path.basename(os.path.normpath(run)),
        "evals": len(rows),
        "iterations": rows[-1]["iteration"],
        "final": r[-1],
        "best": max(r),
        "auc": sum(r) / len(r),
        "q": float(rows[-1]["avg_q"]),
        "seconds": float(rows[-1]["wall_seconds"]),
    }


def main(runs):
    print("| variant | iterations | final avg reward/step | best | mean over evals | final avg Q | wall s |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for run in runs:
        s = summarize(run)
        print(f"| {s['run']} | {s['iterations']} | {s['final']:.4f} | {s['best']:.4f} | "
              f"{s['auc']:.4f} | {s['q']:.3f} | {s['seconds']:.0f} |")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        raise SystemExit(__doc__)
    main(sys.argv[1:])

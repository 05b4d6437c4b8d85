#!/usr/bin/env python3
"""Summarise run directories (metrics.csv) into a markdown table: final and best average
reward per step, area under the reward curve (mean over evaluations), last average Q.
Usage: scripts/summarize.py RUN_DIR [RUN_DIR ...]
       scripts/summarize.py --across-seeds ROOT [ROOT ...]
         (each ROOT holds one seed's <variant>/ run directories, as scripts/variants.sh writes;
          prints per variant the mean and the min..max over the ROOTs)"""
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


def across_seeds(roots):
    variants = [f"{arch}-{rule}" for arch in ("C-DACN", "DACN") for rule in ("S", "TD", "G", "H")]
    print(f"| variant | seeds | final avg reward/step: mean (min..max) | mean over evals: mean (min..max) |")
    print("|---|---:|---:|---:|")
    for v in variants:
        runs = [os.path.join(r, v) for r in roots if os.path.isfile(os.path.join(r, v, "metrics.csv"))]
        if not runs:
            continue
        s = [summarize(r) for r in runs]
        f = [x["final"] for x in s]
        a = [x["auc"] for x in s]
        print(f"| {v} | {len(s)} | {sum(f)/len(f):.4f} ({min(f):.4f}..{max(f):.4f}) | "
              f"{sum(a)/len(a):.4f} ({min(a):.4f}..{max(a):.4f}) |")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        raise SystemExit(__doc__)
    if sys.argv[1] == "--across-seeds":
        across_seeds(sys.argv[2:])
    else:
        main(sys.argv[1:])

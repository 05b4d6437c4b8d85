#!/usr/bin/env bash
# Plots average reward per step and average Q against iteration (the layout of the thesis's
# Figures 7 and 8) for run directories, one line per run, into a PNG. Needs gnuplot
# (apt-get install gnuplot-nox). Usage: scripts/plot.sh OUT.png "TITLE" RUN_DIR [RUN_DIR ...]
set -euo pipefail
out=${1:?usage: scripts/plot.sh OUT.png TITLE RUN_DIR...}
title=${2:?usage: scripts/plot.sh OUT.png TITLE RUN_DIR...}
shift 2
command -v gnuplot >/dev/null || { echo "plot.sh: gnuplot not found (apt-get install gnuplot-nox)" >&2; exit 2; }
plots_r="" plots_q=""
for run in "$@"; do
  [ -f "$run/metrics.csv" ] || { echo "plot.sh: no metrics.csv in $run" >&2; exit 2; }
  name=$(basename "$run")
  plots_r+="'$run/metrics.csv' using 1:2 with lines lw 2 title '$name', "
  plots_q+="'$run/metrics.csv' using 1:3 with lines lw 2 title '$name', "
done
gnuplot <<GP
set terminal pngcairo size 1200,450 font ",10"
set output '$out'
set datafile separator ','
set key autotitle columnhead
set multiplot layout 1,2 title '$title'
set xlabel 'iteration'
set ylabel 'average reward per step'
set key bottom right
set grid
plot ${plots_r%, }
set ylabel 'average Q(s, pi(s))'
set key top left
plot ${plots_q%, }
unset multiplot
GP

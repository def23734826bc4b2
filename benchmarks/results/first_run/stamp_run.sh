#!/bin/bash
# README's first command, run in a terminal (script gives it a pty, so its output is line-buffered as a user sees it),
# each output line stamped with the seconds since the start. Run from a checkout with its venv active.
start=$(date +%s.%N)
script -q -e -c "sb3-peril train --algo peril --env Reach2D-v0 --budget cpu --seed 0" /dev/null | stdbuf -oL tr '\r' '\n' | while IFS= read -r line; do
  now=$(date +%s.%N); printf '%8.1f %s\n' "$(echo "$now - $start" | bc)" "$line"
done
end=$(date +%s.%N); printf 'TOTAL %.1f\n' "$(echo "$end - $start" | bc)"

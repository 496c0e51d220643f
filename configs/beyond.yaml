# The goal of the learners beyond the paper: the `beyond2` preset
# (patrol_cli/strategies/learners/presets.py BEYOND2: `beyond` with epsilon 0.05, the winner
# of the pre-registered second search in docs/beyond-notes.md) on
# Maps A and B with real weights, 2-25 agents, 10 seeds, the paper's 6 M training cycles and
# 23 k evaluation cycles, against Single Cycle, the tuned Heuristic Coordinator and CR.
# Committed before the run (design first, results after).
name: beyond
description: The beyond2 preset against SC, HC and CR on Maps A and B (the goal run)
maps: [map_b, map_a]
weights: real
strategies:
  - {name: gbla, preset: beyond2, seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]}
  - sc
  - hc
  - cr
agents: [2, 5, 10, 15, 25]
seeds: [0, 1, 2, 3, 4]
start: random
train: {cycles: 6000000, log_every: 100000, checkpoint_every: 3000000}
eval: {cycles: 23000, warmup: 2000}
output: results/beyond/goal

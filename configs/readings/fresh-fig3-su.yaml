# Readings study (docs/readings.md), reading 5 for C5: the literal SU policies (fig4-unit's
# 10-agent runs) evaluated fresh; run with --policy on fig4-unit's output.
name: readings-fresh-fig3-su
description: the literal SU policies at 10 agents on unit weights, evaluated fresh
maps: [map_b]
weights: unit
strategies:
  - {name: bbla, reward: selfish, seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]}
  - {name: gbla, reward: selfish, seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]}
agents: [10]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
start: random
train: {cycles: 6000000, log_every: 100000, checkpoint_every: 6000000}
eval: {cycles: 23000, warmup: 2000, start: fresh}

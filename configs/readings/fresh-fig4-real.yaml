# Readings study (docs/readings.md), reading 5: fresh evaluation of the literal learners.
# Run with --policy on fig4-real's output: the same run ids, so the same trained tables
# (training does not depend on eval.start); evaluation then starts from new random
# positions with every node's idleness 0.
name: readings-fresh-fig4-real
description: the literal BBLA/GBLA policies of fig4-real, evaluated fresh
maps: [map_b]
weights: real
strategies:
  - {name: bbla, reward: selfish, seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]}
  - {name: gbla, reward: selfish, seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]}
agents: [2, 5, 10, 15, 25]
seeds: [0, 1, 2, 3, 4]
start: random
train: {cycles: 6000000, log_every: 100000, checkpoint_every: 6000000}
eval: {cycles: 23000, warmup: 2000, start: fresh}

# The ablation of the options beyond the paper, on Map B (real weights, every population): the
# paper's learners, each option alone on BBLA (the preset's base), GBLA with the preset's
# options but its intention bits kept, the preset `beyond`, and `beyond2` (the preset with
# epsilon 0.05, the winner of the second search in docs/beyond-notes.md). Reduced scale (3
# seeds, 2 M training cycles) to keep `make reproduce-beyond` within its time budget; the goal
# run has the full scale.
name: beyond-ablation
description: Each option alone and combined, Map B, real weights
maps: [map_b]
weights: real
strategies:
  - {name: bbla}
  - {name: gbla}
  - {name: bbla, objective: average}
  - {name: bbla, state: levels, levels: 3}
  - {name: bbla, coordination: avoid_announced}
  - {name: bbla, reward: ex_gbla}
  - {name: gbla, preset: beyond, intention_bits: true}
  - {name: bbla, preset: beyond}
  - {name: bbla, preset: beyond2}
  - {name: sc, seeds: [0]}
agents: [2, 5, 10, 15, 25]
seeds: [0, 1, 2]
start: random
train: {cycles: 2000000, log_every: 100000, checkpoint_every: 2000000}
eval: {cycles: 23000, warmup: 2000}
output: results/beyond/ablation

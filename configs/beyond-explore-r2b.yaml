# The second search for a preset beyond the paper, stage 2 (docs/beyond-notes.md, "The second
# search"): the changes of every eligible stage-1 arm with a distance to the goal D below the
# control's, merged into one arm, as tools/beyond_screen.py printed after stage 1: epsilon
# 0.05 and rho_forget 0.0001. Same
# maps, populations, seeds and scale as stage 1; SC and HC come from stage 1's results.
name: beyond-explore-r2b
description: The second beyond preset search (stage 2), Maps A and B
maps: [map_b, map_a]
weights: real
strategies:
  - {name: bbla, preset: beyond, epsilon: 0.05, rho_forget: 0.0001}
agents: [2, 5, 10, 15, 25]
seeds: [10, 11, 12]
start: random
train: {cycles: 3000000, log_every: 100000, checkpoint_every: 3000000}
eval: {cycles: 23000, warmup: 2000}
output: results/beyond/explore-r2b

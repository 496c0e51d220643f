# The second search for a preset beyond the paper, stage 1 (pre-registered in
# docs/beyond-notes.md, "The second search", committed before this spec ran): the frozen
# `beyond` preset (control) and one change to it per arm, on Maps A and B only, real weights,
# 2-25 agents, at the first screen's reduced scale (3 M training cycles, 23 k evaluation
# cycles) on seeds 10-12, which neither the first screen (seeds 0-2) nor the full-scale goal
# run (seeds 0-9) uses. SC and the tuned HC on the same seeds are the references of the
# selection rule (tools/beyond_screen.py).
name: beyond-explore-r2
description: The second beyond preset search (stage 1), Maps A and B
maps: [map_b, map_a]
weights: real
strategies:
  - {name: bbla, preset: beyond}
  - {name: bbla, preset: beyond, levels: 2}
  - {name: bbla, preset: beyond, level_scale: 0.5}
  - {name: bbla, preset: beyond, level_scale: 0.75}
  - {name: bbla, preset: beyond, levels: 2, level_scale: 0.5}
  - {name: bbla, preset: beyond, came: false}
  - {name: bbla, preset: beyond, rho_forget: 0.0001}
  - {name: bbla, preset: beyond, epsilon: 0.05}
  - {name: sc, seeds: [10]}
  - hc
agents: [2, 5, 10, 15, 25]
seeds: [10, 11, 12]
start: random
train: {cycles: 3000000, log_every: 100000, checkpoint_every: 3000000}
eval: {cycles: 23000, warmup: 2000}
output: results/beyond/explore-r2

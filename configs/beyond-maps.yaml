# The `beyond2` preset (the winner of the second search in docs/beyond-notes.md), unchanged,
# on every other shipped map at 2, 5 and 10 agents against CR, HC and SC (real weights).
# 3 seeds and 3 M training cycles (half the paper's) to keep `make reproduce-beyond` within
# its time budget.
name: beyond-maps
description: The beyond2 preset on the other shipped maps
maps: [map_grid, map_islands, map_corridor, map_circle, map_cicles_corridor, grid, 1r5, example,
       cumberland, DIAG_labs, DIAG_floor1, ctcv, broughton]
weights: real
strategies:
  - {name: gbla, preset: beyond2}
  - cr
  - hc
  - {name: sc, seeds: [0]}
agents: [2, 5, 10]
seeds: [0, 1, 2]
start: random
train: {cycles: 3000000, log_every: 100000, checkpoint_every: 3000000}
eval: {cycles: 23000, warmup: 2000}
output: results/beyond/maps

# As neural-maps.yaml, in world: robots (patrolling_sim's Stage runs as the sources support),
# gnn at its defaults only.
# The same cells (real weights; 2, 5, 10, 15, 25 agents; 10 seeds) beside Single Cycle,
# the Heuristic Coordinator and Conscientious Reactive, in the paper's protocol.
name: neural-maps-robots
description: "gnn (committed policy) vs SC, HC, CR on Maps A and B, world: robots"
maps: [map_a, map_b]
weights: real
strategies: [gnn, sc, hc, cr]
agents: [2, 5, 10, 15, 25]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
start: random
eval: {cycles: 115000, warmup: 10000}  # 23,000 s after 2,000 s at 5 cycles/s
world: robots
output: results/neural/maps-robots

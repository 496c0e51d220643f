# As neural-maps-together.yaml, in world: robots (read beside neural-maps-robots.yaml's
# baselines).
name: neural-maps-robots-together
description: "gnn[decide=together] on Maps A and B, world: robots (the design's first arm)"
maps: [map_a, map_b]
weights: real
strategies: [{name: gnn, decide: together}]
agents: [2, 5, 10, 15, 25]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
start: random
eval: {cycles: 115000, warmup: 10000}  # 23,000 s after 2,000 s at 5 cycles/s
world: robots
output: results/neural/maps-robots-together

# The design's first arm, on the cells of neural-maps.yaml (whose baselines it is read
# beside): gnn greedy, the agents of a cycle deciding together on one picture.
name: neural-maps-together
description: gnn[decide=together, greedy=true] on Maps A and B, ideal world (the design's first arm)
maps: [map_a, map_b]
weights: real
strategies: [{name: gnn, decide: together, greedy: true}]
agents: [2, 5, 10, 15, 25]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
start: random
eval: {cycles: 23000, warmup: 2000}
output: results/neural/maps-together

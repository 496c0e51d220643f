# Added after configs/neural-maps.yaml's results: the greedy policy moved in platoons
# (on Map A with 25 agents, 91 % of its decisions shared their cycle and edge with
# another agent's, 5 % when drawn). The same cells, gnn drawing its moves from the
# policy (greedy: false), reported beside the design's arm, which stays its verdict.
name: neural-maps-sampled
description: gnn[greedy=false] on Maps A and B, ideal world (a diagnosis arm)
maps: [map_a, map_b]
weights: real
strategies: [{name: gnn, greedy: false}]
agents: [2, 5, 10, 15, 25]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
start: random
eval: {cycles: 23000, warmup: 2000}
output: results/neural/maps-sampled

# Added after the design's first arm had moved in platoons (on Map A with 25 agents, 91 %
# of its decisions shared their cycle and edge with another agent's, 5 % when drawn):
# the same cells, gnn deciding together and drawing its moves from the policy, read
# beside neural-maps.yaml's baselines.
name: neural-maps-sampled
description: gnn[decide=together, greedy=false] on Maps A and B, ideal world
maps: [map_a, map_b]
weights: real
strategies: [{name: gnn, decide: together, greedy: false}]
agents: [2, 5, 10, 15, 25]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
start: random
eval: {cycles: 23000, warmup: 2000}
output: results/neural/maps-sampled

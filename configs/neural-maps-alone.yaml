# The ablation without communication, on the cells of neural-maps.yaml (read beside its
# baselines): every message is lost, so each agent knows only the visits it made itself,
# and it sees no other agent (others: false). The policy is the committed one, trained
# with communication; nothing is retrained.
name: neural-maps-alone
description: "gnn[others=false] with every message lost, Maps A and B (an ablation)"
maps: [map_a, map_b]
weights: real
strategies: [{name: gnn, others: false}]
agents: [2, 5, 10, 15, 25]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
start: random
eval: {cycles: 23000, warmup: 2000}
world: {communication: {loss: 1.0}}
output: results/neural/maps-alone

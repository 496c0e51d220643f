# The graph-neural patroller on Maps A and B, which it never saw (make reproduce-neural):
# The goal's cells (real weights; 2, 5, 10, 15, 25 agents; 10 seeds) beside Single Cycle,
# the Heuristic Coordinator and Conscientious Reactive, in the paper's protocol.
# gnn at its defaults: the agents of a cycle deciding in turn, each drawing its move from
# the policy (chosen on held-out generated maps, patrol_cli/studies/neural.py).
name: neural-maps
description: gnn (committed policy) vs SC, HC, CR on Maps A and B, ideal world
maps: [map_a, map_b]
weights: real
strategies: [gnn, sc, hc, cr]
agents: [2, 5, 10, 15, 25]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
start: random
eval: {cycles: 23000, warmup: 2000}
output: results/neural/maps

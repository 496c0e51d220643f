# Attrition (the dynamics study's scenario 3): at cycle 8,000 of the evaluation, 3 of 10
# agents, drawn with the run's generator, leave the patrol. gnn at its defaults beside
# Single Cycle, the Heuristic Coordinator and Conscientious Reactive, ideal world.
name: neural-attrition
description: gnn vs SC, HC, CR when 3 of 10 agents leave at cycle 8,000, Maps A and B
maps: [map_a, map_b]
weights: real
strategies: [gnn, sc, hc, cr]
agents: [10]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
start: random
eval: {cycles: 23000, warmup: 2000}
events:
  - {at: 8000, remove_agents: 3}
output: results/neural/attrition

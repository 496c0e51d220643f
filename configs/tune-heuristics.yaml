# Honest baselines: sweep the weights of hcr and the weights and pathfinder lambda of
# hpcc and hc (docs/baselines.md). w_i is fixed at 1: the utility's argmax depends only on w_d / w_i.
# Run: patrol eval configs/tune-heuristics.yaml --workers 2
# Table and chosen defaults: python tools/tune_heuristics.py (-> docs/baselines.md).
name: tune-heuristics
description: Weights and lambda of hcr, hpcc and hc on Maps A and B (the tuning sweep)
maps: [map_a, map_b]
weights: real
agents: [5, 10, 25]
seeds: [0, 1, 2, 3, 4]
start: random
eval: {cycles: 23000, warmup: 2000}
strategies:
  # Context: the untuned family.
  - random
  - cr
  - cc
  - sc
  # hcr: w_d in {0, 0.25, 0.5, 1, 2}.
  - {name: hcr, w_i: 1, w_d: 0}
  - {name: hcr, w_i: 1, w_d: 0.25}
  - {name: hcr, w_i: 1, w_d: 0.5}
  - {name: hcr, w_i: 1, w_d: 1}
  - {name: hcr, w_i: 1, w_d: 2}
  # hpcc: w_d x lambda.
  - {name: hpcc, w_i: 1, w_d: 0, lambda: 0}
  - {name: hpcc, w_i: 1, w_d: 0, lambda: 0.5}
  - {name: hpcc, w_i: 1, w_d: 0, lambda: 1}
  - {name: hpcc, w_i: 1, w_d: 0.25, lambda: 0}
  - {name: hpcc, w_i: 1, w_d: 0.25, lambda: 0.5}
  - {name: hpcc, w_i: 1, w_d: 0.25, lambda: 1}
  - {name: hpcc, w_i: 1, w_d: 0.5, lambda: 0}
  - {name: hpcc, w_i: 1, w_d: 0.5, lambda: 0.5}
  - {name: hpcc, w_i: 1, w_d: 0.5, lambda: 1}
  - {name: hpcc, w_i: 1, w_d: 1, lambda: 0}
  - {name: hpcc, w_i: 1, w_d: 1, lambda: 0.5}
  - {name: hpcc, w_i: 1, w_d: 1, lambda: 1}
  - {name: hpcc, w_i: 1, w_d: 2, lambda: 0}
  - {name: hpcc, w_i: 1, w_d: 2, lambda: 0.5}
  - {name: hpcc, w_i: 1, w_d: 2, lambda: 1}
  # hc: w_d x lambda.
  - {name: hc, w_i: 1, w_d: 0, lambda: 0}
  - {name: hc, w_i: 1, w_d: 0, lambda: 0.5}
  - {name: hc, w_i: 1, w_d: 0, lambda: 1}
  - {name: hc, w_i: 1, w_d: 0.25, lambda: 0}
  - {name: hc, w_i: 1, w_d: 0.25, lambda: 0.5}
  - {name: hc, w_i: 1, w_d: 0.25, lambda: 1}
  - {name: hc, w_i: 1, w_d: 0.5, lambda: 0}
  - {name: hc, w_i: 1, w_d: 0.5, lambda: 0.5}
  - {name: hc, w_i: 1, w_d: 0.5, lambda: 1}
  - {name: hc, w_i: 1, w_d: 1, lambda: 0}
  - {name: hc, w_i: 1, w_d: 1, lambda: 0.5}
  - {name: hc, w_i: 1, w_d: 1, lambda: 1}
  - {name: hc, w_i: 1, w_d: 2, lambda: 0}
  - {name: hc, w_i: 1, w_d: 2, lambda: 0.5}
  - {name: hc, w_i: 1, w_d: 2, lambda: 1}
  # Extension: hc's optimum sat on the edge of the grid above (w_d = 2), and hcr's between
  # 0.25 and 1, so the sweep goes on past them.
  - {name: hcr, w_i: 1, w_d: 0.75}
  - {name: hc, w_i: 1, w_d: 3, lambda: 0}
  - {name: hc, w_i: 1, w_d: 3, lambda: 0.5}
  - {name: hc, w_i: 1, w_d: 3, lambda: 1}
  - {name: hc, w_i: 1, w_d: 4, lambda: 0}
  - {name: hc, w_i: 1, w_d: 4, lambda: 0.5}
  - {name: hc, w_i: 1, w_d: 4, lambda: 1}
  - {name: hc, w_i: 1, w_d: 6, lambda: 0}
  - {name: hc, w_i: 1, w_d: 6, lambda: 0.5}
  - {name: hc, w_i: 1, w_d: 6, lambda: 1}
  - {name: hc, w_i: 1, w_d: 10, lambda: 0}
  - {name: hc, w_i: 1, w_d: 10, lambda: 0.5}
  - {name: hc, w_i: 1, w_d: 10, lambda: 1}
output: results/tune-heuristics

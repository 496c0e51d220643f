# Readings study (docs/readings.md), reading 4: Fig. 4 on the non-weighted Map B (§5.1's
# simplification; §5.2 does not say). Populations 2, 5, 10 only: a unit-weight learner
# run costs ~7x a real-weight one (a decision every cycle), see docs/readings.md.
# Its 10-agent SU runs are also C5's SU arms (Fig. 3 is this setting).
name: readings-fig4-unit
description: BBLA/GBLA (SU) on unit weights, populations 2-10; CR, HC tuned and as published
maps: [map_b]
weights: unit
strategies:
  - {name: bbla, reward: selfish, seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]}
  - {name: gbla, reward: selfish, seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]}
  - cr
  - hc
  - {name: hc, preset: almeida2004}
agents: [2, 5, 10]
seeds: [0, 1, 2, 3, 4]
start: random
train: {cycles: 6000000, log_every: 100000, checkpoint_every: 6000000}
eval: {cycles: 23000, warmup: 2000}

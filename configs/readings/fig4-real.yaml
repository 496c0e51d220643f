# Readings study, Fig. 4 arms on Map B with real weights: readings 1-3 and both baseline
# sets. docs/readings.md has the design; READINGS in patrol_cli/studies/readings.py says
# which arms make each reading.
name: readings-fig4-real
description: BBLA/GBLA (SU) literal, per-decision discount, gamma per mean step; CR, HC tuned and as published
maps: [map_b]
weights: real
strategies:
  # 1. literal: SMDP, gamma 0.9 per cycle (today's defaults; the same runs as paper-fig4)
  - {name: bbla, reward: selfish, seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]}
  - {name: gbla, reward: selfish, seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]}
  # 2. per-decision discount (the MDP of §4.1, before §4.2's correction)
  - {name: bbla, reward: selfish, discount: mdp, seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]}
  - {name: gbla, reward: selfish, discount: mdp, seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]}
  # 3. gamma per mean step: gamma_cycle^(mean edge travel time) = 0.9
  - {name: bbla, reward: selfish, gamma_per: mean_step, seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]}
  - {name: gbla, reward: selfish, gamma_per: mean_step, seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]}
  # baselines: tuned (docs/baselines.md) and as first published (docs/readings.md)
  - cr
  - hc
  - {name: hc, preset: almeida2004}
agents: [2, 5, 10, 15, 25]
seeds: [0, 1, 2, 3, 4]
start: random
train: {cycles: 6000000, log_every: 100000, checkpoint_every: 6000000}
eval: {cycles: 23000, warmup: 2000}

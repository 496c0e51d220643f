# Readings study (docs/readings.md), reading 6 (C5 only): the wonderful-life utility, Fig. 3's
# setting (Map B, unit weights, 10 agents). Each arm changes one choice from the literal
# WLU (announcement-based, lambda = 1). The SU arms are fig4-unit.yaml's 10-agent runs.
name: readings-fig3-wlu
description: BBLA/GBLA WLU, announced vs same-cycle penalty, lambda 1 vs 0.5, 10 agents, unit weights
maps: [map_b]
weights: unit
strategies:
  # literal: announced, lambda = 1 (today's defaults; the same runs as paper-fig3)
  - {name: bbla, reward: wonderful_life}
  - {name: gbla, reward: wonderful_life}
  # the stricter reading: only agents arriving at the same node in the same cycle
  - {name: bbla, reward: wonderful_life, wlu: same_cycle}
  - {name: gbla, reward: wonderful_life, wlu: same_cycle}
  # the penalty size lambda = 0.5
  - {name: bbla, reward: wonderful_life, wlu_penalty: 0.5}
  - {name: gbla, reward: wonderful_life, wlu_penalty: 0.5}
agents: [10]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
start: random
train: {cycles: 6000000, log_every: 100000, checkpoint_every: 6000000}
eval: {cycles: 23000, warmup: 2000}

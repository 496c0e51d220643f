# The changing world of configs/dynamic.yaml in a robot's world: patrolling_sim's
# (world: robots: 1 m/s, 5 cycles per second, a 3 s goal wait, the 2 m / 3 s / 10 s
# interference, messages 0.2 s late) with one message in five lost. Not a spec: a study
# (patrol study dynamics --config configs/dynamic-robots.yaml). Design fixed before any run.
name: dynamic-robots
description: "Recovery on Map B, 10 agents, in world: robots with 20 % of messages lost"
output: results/dynamic/robots
base:
  maps: [map_b]
  weights: real
  agents: [10]
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  strategies: [bbla, gbla, cr, {name: hc}, sc]   # hc and the learners read shared idleness
  world: {profile: robots, communication: {delay: 0.2, loss: 0.2}}
  learning: {gamma: 0.9, epsilon: 0.1, alpha_offset: 2, alpha_scale: 15}   # Table 1
  # Map B has no scale: a unit is a metre, so an edge of 10 units is 10 s at 1 m/s.
  # 6,000,000 cycles of training (1.2 M s); 23,000 s measured after 2,000 s, in 100 s
  # windows (500 cycles), a steady state the mean of 20 windows (2,000 s).
  train: {cycles: 6000000, log_every: 500000, checkpoint_every: 6000000}
  eval: {cycles: 115000, warmup: 10000, series_every: 500, steady_windows: 20}
learning_on: {strategies: [bbla, gbla], epsilon: 0.1}
scenarios:
  block:
    title: "1. An edge blocked mid-evaluation and reopened"
    description: >-
      The edge v21 -- v22 is blocked 8,000 s into the evaluation (cycle 40,000) and
      reopened at 16,000 s (cycle 80,000).
    value: average_idleness
    events:
      - {at: 40000, block_edge: [v21, v22]}
      - {at: 80000, open_edge: [v21, v22]}
  attrition:
    title: "2. Attrition: 3 of 10 agents lost"
    description: >-
      8,000 s into the evaluation (cycle 40,000) three agents, drawn with the run's
      generator, leave the patrol.
    value: average_idleness
    events:
      - {at: 40000, remove_agents: 3}

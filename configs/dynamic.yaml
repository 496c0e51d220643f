# A changing world. Not a spec: a study of four scenarios, each run as two
# specs (patrol study dynamics; make reproduce-dynamic). Design fixed before any run.
name: dynamic
description: "Recovery after scripted changes on Map B, 10 agents: who recovers, how fast"
output: results/dynamic
base:
  maps: [map_b]
  weights: real
  agents: [10]
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  strategies: [bbla, gbla, cr, {name: hc}, sc]   # hc: the tuned defaults (docs/baselines.md)
  learning: {gamma: 0.9, epsilon: 0.1, alpha_offset: 2, alpha_scale: 15}   # Table 1
  train: {cycles: 6000000, log_every: 100000, checkpoint_every: 6000000}
  # 23,000 measured cycles (the paper's) after 2,000 of warm-up; events at multiples of
  # the 100-cycle windows; a steady state is the mean of 20 windows (2,000 cycles).
  eval: {cycles: 23000, warmup: 2000, series_every: 100, steady_windows: 20}
# The learners once more, with learning kept on during evaluation (epsilon as in training).
learning_on: {strategies: [bbla, gbla], epsilon: 0.1}
scenarios:
  block:
    title: "1. An edge blocked mid-evaluation and reopened"
    description: >-
      The edge v21 -- v22 (between Map B's two nodes of degree 5; its loss keeps the map
      connected) is blocked at cycle 8,000 of the evaluation and reopened at 16,000.
    value: average_idleness
    events:
      - {at: 8000, block_edge: [v21, v22]}
      - {at: 16000, open_edge: [v21, v22]}
  priority:
    title: "2. Five nodes' priority rises to 4"
    description: >-
      At cycle 8,000 nodes v1, v11, v21, v31 and v41 (fixed by id before any run) get
      priority 4; the figures are of the priority-weighted average idleness.
    value: weighted_average_idleness
    events:
      - {at: 8000, priority: {v1: 4, v11: 4, v21: 4, v31: 4, v41: 4}}
  attrition:
    title: "3. Attrition: 3 of 10 agents lost"
    description: At cycle 8,000 three agents, drawn with the run's generator, leave the patrol.
    value: average_idleness
    events:
      - {at: 8000, remove_agents: 3}
  reinforcement:
    title: "4. Reinforcement: 5 agents added"
    description: >-
      At cycle 8,000 five agents join at nodes drawn with the run's generator (learners:
      with untrained, zero tables).
    value: average_idleness
    events:
      - {at: 8000, add_agents: 5}

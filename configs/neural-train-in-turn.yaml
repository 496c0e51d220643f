# The second stage of gnn's training (make train-neural): from the first stage's policy
# (neural-train.yaml), the agents of a cycle decide in turn, each seeing the targets of
# those before it, as gnn does at its defaults. Generated maps only, with a seed of its
# own; the same PPO settings.
name: neural-train-in-turn
neural:
  seed: 1
  init: results/neural/train/policy.pt
  decide: in_turn
  updates: 40
  episodes: 8          # per process and update
  intervals: 8.0       # an episode: 8 revisit intervals S of its map and team
  tail: 1.0
  horizon: 2.0         # discount time constant: 2 revisit intervals
  lmbda: 0.95
  epochs: 4
  minibatch: 512
  lr: 0.0003
  clip: 0.2
  entropy: 0.01
  critic_coeff: 0.5
  hidden: 64
  layers: 3
  processes: 2
  threads: 1
  checkpoint_every: 10
  worlds: [ideal, robots]
  maps:
    nodes_min: 10
    nodes_max: 150
    agents_min: 1
    agents_max: 25
    length_min: 3.0
    length_max: 30.0
    families: [geometric, grid, tree, ring]
output: results/neural/train-in-turn

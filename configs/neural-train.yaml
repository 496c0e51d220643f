# The graph-neural patroller's training, first stage (make train-neural): generated maps
# only, never a shipped one; the agents of a cycle decide together. 2 processes under
# torch.distributed, one core each; about 45 minutes. The second stage,
# neural-train-in-turn.yaml, continues from its policy.
name: neural-train
neural:
  seed: 0
  updates: 80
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
output: results/neural/train

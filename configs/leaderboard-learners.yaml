# The learners on the leaderboard (make leaderboard-learners): BBLA, GBLA and the `beyond2`
# preset (the winner of the second search in docs/beyond-notes.md, the best preset of the
# learners beyond the paper), each trained
# on the map it is evaluated on (6 M training cycles, the paper's),
# on Maps A and B and three patrolling_sim maps (grid, example, cumberland: the maps the
# reference implementation tabulates GBS parameters for) at 2, 5 and 10 agents. 2 seeds,
# not the board's 5, to keep the heavy run within 15 minutes on 2 cores; evaluation as on
# the board (23 k cycles after 2 k of warm-up, real weights, random starts). The report
# (LEARNERS.md) sets every learner cell beside the board's best non-learner, SC and HC.
name: leaderboard-learners
description: BBLA, GBLA and the beyond2 preset, trained per map, on five maps at 2, 5, 10 agents
maps: [map_a, map_b, grid, example, cumberland]
weights: real
strategies:
  - bbla
  - gbla
  - {name: gbla, preset: beyond2}
agents: [2, 5, 10]
seeds: [0, 1]
start: random
train: {cycles: 6000000, log_every: 500000, checkpoint_every: 6000000}
eval: {cycles: 23000, warmup: 2000}
output: results/leaderboard/learners

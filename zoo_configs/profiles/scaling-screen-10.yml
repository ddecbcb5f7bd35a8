# The tenth stage of the plain-learner screen at scale (stages 1-9: scaling-screen*.yml): entity inputs over
# stage 9's pick (VDN at width 128 with 3-step returns and learning rate 1e-3) on spread-10, seeds 0-2, 300k.
#   marl bench --profile scaling-screen-10 --results results/scaling-screen-10 --jobs 2
#   marl report results/scaling-screen-10
#
# Plan, fixed after stage 9 and before any run of this one. What the learners miss (fixed_assignment.py, 100
# episodes): on spread-10 "every agent steers to its nearest landmark" scores -326.7, 69 % of the way from random
# to the matching heuristic, and "the nearest landmark no other agent is nearer to" -298.1, 78 %; the best learner
# so far ends at 31-37 %, below the first. Each needs an argmin over the observation's landmark slots, which a
# shared MLP-GRU has to build across 10 fixed slots. Hypothesis: with the landmarks and the other agents sorted
# nearest first (`entity_order: distance`), the nearest landmark always sits in the first slot, and the learner
# finds at least the nearest-landmark convention. The main grid is stage 9's learning-rate-1e-3 row, copied in
# from results/scaling-screen-9 (same settings). Rule: a row that beats it (-441.9 +- 2.7) by more than the
# larger seed std goes to 1M on unseen seeds 9-11, for VDN and QMIX.
name: scaling-screen-10
budget: 300000
seeds: [0, 1, 2]
algos: [vdn]
prompts: [none]
tasks: [spread-10]
eval_freq: 20000
eval_episodes: 20
save_freq: 100000
report_steps: [50000, 100000, 200000, 300000]
random_episodes: 200
params:
  n_envs: 8
  env_backend: vector
  target_update_interval: 1600   # the `scaling` profile's value
  hidden_dim: 128
  n_step: 3
  learning_rate: 0.001

ablations:
  entity_order:
    title: VDN at width 128 with 3-step returns and learning rate 1e-3, the task's slots or sorted by distance
    algo: vdn
    prompt: none
    task: spread-10
    seeds: [0, 1, 2]
    param: entity_order
    values: [none, distance]

# Stage 10's pick confirmed at the issue's 1M env steps: entity_order distance (landmarks and other agents sorted
# nearest first) over QMIX and VDN at width 128 with 3-step returns and learning rate 1e-3, on spread-10, seeds
# 9-11, which no run has used.
#   marl bench --profile scaling-confirm-entity --results results/scaling-confirm-entity --jobs 2
#   marl report results/scaling-confirm-entity
#
# Plan, fixed by stage 10's rule (scaling-screen-10.yml) before any run of this profile. The issue's bar, judged on
# the QMIX rows: at 1M, spread-10's seed mean at least 50 % of the way from random to the heuristic and no seed's
# final more than 10 % of that range below its own best. The rows without the order on other seeds
# (scaling-confirm-lr, seeds 6-8) are the reference, so a lead smaller than their seed std is no lead. The QMIX
# runs go first; spread-20 (the issue's second bar, 30 %) follows in another profile.
name: scaling-confirm-entity
budget: 1000000
seeds: [9, 10, 11]
algos: [qmix, vdn]
prompts: [none]
tasks: [spread-10]
eval_freq: 20000
eval_episodes: 20
save_freq: 100000
report_steps: [100000, 300000, 500000, 1000000]
random_episodes: 200
params:
  n_envs: 8
  env_backend: vector
  target_update_interval: 1600   # the `scaling` profile's value
  hidden_dim: 128
  n_step: 3
  learning_rate: 0.001
  entity_order: distance

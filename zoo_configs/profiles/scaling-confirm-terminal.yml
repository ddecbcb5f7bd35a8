# Stage 11's pick confirmed at the issue's 1M env steps: QMIX at width 128 with 3-step returns, learning rate 1e-3
# and entity_order distance, with the 25-step time limit made terminal (`time_limit_bootstrap: false`, as
# epymarl's MPE wrapper does), on spread-10, seeds 12-14, which no run has used.
#   marl bench --profile scaling-confirm-terminal --results results/scaling-confirm-terminal --jobs 3
#   marl report results/scaling-confirm-terminal
#
# Plan, fixed by stage 11's rule (scaling-screen-11.yml) before any run of this profile; written when that row's
# first two seeds had ended above the main grid by more than its seed std, and committed before its third seed
# and the LayerNorm row had finished (the rule is applied to them before the reading names a pick). The issue's bar:
# at 1M, spread-10's seed mean at least 50 % of the way from random to the heuristic and no seed's final more than
# 10 % of that range below its own best. The same settings with the time limit bootstrapped ended at 40 % on seeds
# 9-11 (scaling-confirm-entity), one seed falling 29 % of the range; that set is the reference.
name: scaling-confirm-terminal
budget: 1000000
seeds: [12, 13, 14]
algos: [qmix]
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
  time_limit_bootstrap: false

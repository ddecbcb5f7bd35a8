# Confirmation of the plain-learner screen at scale (scaling-screen*.yml, stages 1-7) on spread-10: the row the
# decision rule of stages 6 and 7 picked, at the issue's 1M env steps, on seeds 3-5, which no stage has run.
#   marl bench --profile scaling-confirm-10 --results results/scaling-confirm-10 --jobs 2
#   marl report results/scaling-confirm-10
#
# Plan, fixed before any run of this one. Rule (scaling-screen-7.yml): of stages 6 and 7, the row with the best
# seed mean at 300k, provided it beats stage 4's -490 by more than the larger of the two rows' seed std. That is
# VDN at width 128 with 3-step returns: -456.5 +- 8.7 at 300k against -490.2 +- 9.8 (the reports' std over
# seeds). The other rows: 5-step returns -458.6 +- 6.4, target updates every 400 episodes -469.3 +- 5.7, a
# learning rate of 1e-3 with two gradient steps -476.1 +- 4.9, two gradient steps -482.5 +- 19.6 (VDN) and
# -488.1 +- 5.2 (QMIX). The issue's bar: the seed mean at 1M at least 50 % of the way from random to the
# heuristic, and no seed's final more than 10 % of that range below its own best.
name: scaling-confirm-10
budget: 1000000
seeds: [3, 4, 5]
algos: [vdn]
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

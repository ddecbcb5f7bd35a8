# The issue's own learner, plain QMIX, with the settings of the best 300k row of the spread-10 screen
# (scaling-screen*.yml), at the issue's 1M env steps on spread-10 and spread-20, seeds 3-5.
#   marl bench --profile scaling-confirm-qmix --results results/scaling-confirm-qmix --jobs 2
#   marl report results/scaling-confirm-qmix
#
# Plan, fixed before any run of this profile. Hypothesis: QMIX at width 128 with 3-step returns, the best seed
# mean at 300k of all eight stages (-451.7 +- 7.1, 28 % of the way, stage 8), keeps improving to 1M as VDN did
# (stage 5: 15 % at 300k, 37 % at 1M). Seeds 3-5 are the issue's confirmation seeds; no QMIX run has used them
# (VDN with 3-step returns ran on them: -441.7 +- 14.3 at 1M, 31 %). spread-20 has never run at width 128 or
# with n-step returns, so its seeds 3-5 are unseen too. The issue's bar: at 1M the seed mean at least 50 % of
# the way from random to the heuristic on spread-10 and 30 % on spread-20, and no seed's final more than 10 %
# of that range below its own best.
name: scaling-confirm-qmix
budget: 1000000
seeds: [3, 4, 5]
algos: [qmix]
prompts: [none]
tasks: [spread-10, spread-20]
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

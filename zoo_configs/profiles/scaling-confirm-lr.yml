# Stage 9's candidate confirmed at the issue's 1M env steps: learning rate 1e-3 over VDN at width 128 with 3-step
# returns, and the same settings for plain QMIX (the issue's own learner), on spread-10, seeds 6-8.
#   marl bench --profile scaling-confirm-lr --results results/scaling-confirm-lr --jobs 2
#   marl report results/scaling-confirm-lr
#
# Plan, fixed after stage 9 (scaling-screen-9.yml) and before any run of this profile. Stage 9's rule: a row that
# beats the main grid (-456.5 +- 8.7 at 300k) by more than the larger seed std goes to 1M on seeds 6-8. Learning
# rate 1e-3 did (-441.9 +- 2.7, +14.7 > 8.7); epsilon over 200k did not (-466.4 +- 7.3). Seeds 6-8 have never run
# on spread-10. Hypothesis: the larger step keeps its lead to 1M, so VDN ends above the 3-step row's -441.7 +- 14.3
# on seeds 3-5 (31 %) and QMIX above its -452.6 +- 2.2 (27 %). Those baselines ran on other seeds, so a lead
# smaller than their seed std is no lead. The issue's bar, judged on the QMIX row: at 1M the seed mean at least
# 50 % of the way from random to the heuristic, and no seed's final more than 10 % of that range below its best.
name: scaling-confirm-lr
budget: 1000000
seeds: [6, 7, 8]
algos: [vdn, qmix]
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

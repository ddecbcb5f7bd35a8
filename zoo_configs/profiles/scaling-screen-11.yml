# The eleventh stage of the plain-learner screen at scale: QMIX's stability with the entity order. The
# confirmation of stage 10 (scaling-confirm-entity.yml, seeds 9-11) took VDN to 65 % of the way on spread-10 at 1M,
# but QMIX with the same settings to 40 %: seed 10 climbed to -414 at 360k, then fell to -503 while its mean Q per
# agent rose from 1.8 to 13.9 and its gradient norms from 60-180 to 300-1200.
#   marl bench --profile scaling-screen-11 --results results/scaling-screen-11 --jobs 2
#   marl report results/scaling-screen-11
#
# Plan, fixed after that confirmation and before any run of this one. Hypothesis: the fall is overestimation that
# the mixer amplifies and that bootstrapping through the 25-step time limit lets grow without bound. One change per
# row over QMIX at width 128, 3-step returns, learning rate 1e-3, entity_order distance, seeds 0-2, at 1M (the fall
# starts after 300k, so a 300k screen would not see it): learning rate 5e-4 (stage 9's 1e-3 was chosen on VDN);
# the time limit made terminal (`time_limit_bootstrap: false`, which bounds the return a Q-value can count);
# LayerNorm in the agent network and the hypernetworks (`layer_norm: true`, RLPD's bound on extrapolation).
# Judged at 1M on the seed mean and on each seed's fall from its best (the issue's 10 % of the range), with the mean
# Q per agent as the diagnostic. Rule: a row that ends above the main grid by more than the larger seed std, or at
# least level with it with no seed falling more than 10 % where the main grid has one, goes to 1M on unseen seeds
# 12-14.
name: scaling-screen-11
budget: 1000000
seeds: [0, 1, 2]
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

ablations:
  step_size:
    title: QMIX with the entity order, learning rate 1e-3 or 5e-4
    algo: qmix
    prompt: none
    task: spread-10
    seeds: [0, 1, 2]
    param: learning_rate
    values: [0.001, 0.0005]
  time_limit:
    title: QMIX with the entity order, the time limit bootstrapped or terminal
    algo: qmix
    prompt: none
    task: spread-10
    seeds: [0, 1, 2]
    param: time_limit_bootstrap
    values: [true, false]
  layer_norm:
    title: QMIX with the entity order, without or with LayerNorm
    algo: qmix
    prompt: none
    task: spread-10
    seeds: [0, 1, 2]
    param: layer_norm
    values: [false, true]

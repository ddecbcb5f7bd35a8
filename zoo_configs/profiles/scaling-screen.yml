# The first screen for a plain learner that holds at scale: QMIX (and IQL) on spread-10, screening seeds 0-2 at
# 300k env steps, each row one change over the `scaling` profile's settings (8 envs on the vector backend, hard
# target updates every 1600 episodes, one gradient step per 8 episodes). Seeds 3-5 are kept for confirmation.
#   marl bench --profile scaling-screen --results results/scaling-screen --jobs 2
#   marl report results/scaling-screen
#
# Plan, fixed before any run of this screen started (timing: 20k steps of seed 0, two runs side by side on the
# shared 2-core machine: 1785 steps/s with one gradient step per update, 355 with eight):
# - One task, spread-10 (random -536, the matching heuristic -228); spread-20 costs 2-4x more per step and gets
#   the rows that win here, in a second stage.
# - Rows: plain QMIX and IQL as the `scaling` profile has them; then for QMIX one change each:
#   time_limit_bootstrap false (epymarl's terminal time limit); gradient_steps 4 (4x the updates per env step);
#   layer_norm true (agent network and hypernetworks); tau 0.005 (soft target updates after each gradient step
#   instead of hard ones); learning_rate 2.5e-4 (half); mixing_embed_dim 64 (twice the mixer's width).
# - Reward scaling per agent (team reward / N) is not a row: every row standardises rewards
#   (standardise_rewards, epymarl's default), which divides the reward by its running std, so a constant factor
#   such as 1/N cancels.
# - gradient_steps 8 (the update count of n_envs 1) costs 5x a plain run; it is a stage-2 row if 4 pays.
# - Read at 100k/200k/300k; a row that looks better is a candidate for seeds 3-5 at 1M steps, nothing more.
name: scaling-screen
budget: 300000
seeds: [0, 1, 2]
algos: [qmix, iql]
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

ablations:
  time_limit:
    title: The 25-step time limit bootstrapped (ours) or terminal (epymarl)
    algo: qmix
    prompt: none
    task: spread-10
    seeds: [0, 1, 2]
    param: time_limit_bootstrap
    values: [true, false]
  updates:
    title: Gradient steps per update (one update per 8 finished episodes)
    algo: qmix
    prompt: none
    task: spread-10
    seeds: [0, 1, 2]
    param: gradient_steps
    values: [1, 4]
  layer_norm:
    title: LayerNorm in the agent network's hidden layers and the mixer's hypernetworks
    algo: qmix
    prompt: none
    task: spread-10
    seeds: [0, 1, 2]
    param: layer_norm
    values: [false, true]
  soft_target:
    title: Soft target updates, tau 0.005 per gradient step, instead of hard ones every 1600 episodes
    algo: qmix
    prompt: none
    task: spread-10
    seeds: [0, 1, 2]
    param: tau
    values: [null, 0.005]
  learning_rate:
    title: Learning rate 5e-4 (epymarl) or half of it
    algo: qmix
    prompt: none
    task: spread-10
    seeds: [0, 1, 2]
    param: learning_rate
    values: [5.0e-4, 2.5e-4]
  mixer_width:
    title: Mixer embedding 32 (epymarl) or 64
    algo: qmix
    prompt: none
    task: spread-10
    seeds: [0, 1, 2]
    param: mixing_embed_dim
    values: [32, 64]

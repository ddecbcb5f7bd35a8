# The seventh stage of the plain-learner screen at scale (stages 1-6: scaling-screen*.yml): how fast value
# propagates, for VDN at width 128 on spread-10, seeds 0-2, 300k env steps, the `scaling` profile's settings
# otherwise.
#   marl bench --profile scaling-screen-7 --results results/scaling-screen-7 --jobs 2
#   marl report results/scaling-screen-7
#
# Plan, fixed while stage 6 ran (its VDN rows at two gradient steps seen, -491 / -455 / -501 at 300k; its other
# rows not yet) and before any run of this one. With a hard target update every 1600 episodes (200 updates of
# 8 envs), 1M steps hold 25 target updates and 300k fewer than 8, while a one-step target carries a reward back
# one step per target period through 25-step episodes. Hypothesis: value propagation binds, so n-step returns
# (the new `n_step` option) learn faster than stage 4's one-step VDN (-490 +- 10 at 300k, same seeds, settings
# and code). Rows: n_step 3 and 5; and, for the same hypothesis by another road, target updates 4x as often
# (every 400 episodes, 50 updates; the `scaling` profile left 200 episodes because QMIX diverged with it). The
# main grid is stage 4's row: its three runs are copied in from results/scaling-screen-4 (same settings); that the
# code with `n_step` repeats them was checked on seed 0 over its first 20k steps (the reading says how).
# Decision (replacing stage 6's, which had not yet been applied): of stages 6 and 7, the row with the best seed
# mean at 300k goes to 1M on seeds 3-5 (never run), provided it beats -490 by more than the larger of the two
# rows' seed std; otherwise stage 5's row (VDN at width 128, one gradient step) does.
name: scaling-screen-7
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
  hidden_dim: 128                # stages 2 and 4: the width that moved QMIX and VDN

ablations:
  n_step:
    title: VDN at width 128, n-step returns of 3 or 5 steps
    algo: vdn
    prompt: none
    task: spread-10
    seeds: [0, 1, 2]
    param: n_step
    values: [1, 3, 5]
  target_interval:
    title: VDN at width 128 with one-step targets, hard target updates every 1600 episodes or 400
    algo: vdn
    prompt: none
    task: spread-10
    seeds: [0, 1, 2]
    param: target_update_interval
    values: [1600, 400]

# The eighth stage of the plain-learner screen at scale (stages 1-7: scaling-screen*.yml): combinations over
# stage 7's best row (VDN at width 128 with 3-step returns) on spread-10, seeds 0-2, 300k env steps.
#   marl bench --profile scaling-screen-8 --results results/scaling-screen-8 --jobs 2
#   marl report results/scaling-screen-8
#
# Plan, fixed after stages 6 and 7 and before any run of this one. Three changes each moved VDN at width 128
# beyond its seeds' spread at 300k: 3-step returns (-456.5 +- 8.7), target updates every 400 episodes instead of
# 1600 (-469.3 +- 5.7) and, within its spread, two gradient steps per update (-482.5 +- 19.6), against
# -490.2 +- 9.8 for none.
# Hypothesis: they act on different limits (how far a target reaches, how often it moves, how many updates), so
# each adds to 3-step returns. The main grid is stage 7's 3-step row: its runs are copied in from
# results/scaling-screen-7 (same settings). Rows: 3-step returns plus target updates every 400 episodes; 3-step
# returns plus two gradient steps. And QMIX at width 128 with 3-step returns (the issue's bar is set for QMIX; its
# one-step row: -511 +- 4, stage 2), added after the first minute of the first run and before any result. A
# row that beats the main grid's VDN by more than the larger seed std is the candidate for the next
# confirmation at 1M (seeds 6-8, never run).
name: scaling-screen-8
budget: 300000
seeds: [0, 1, 2]
algos: [vdn, qmix]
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

ablations:
  target_interval:
    title: VDN at width 128 with 3-step returns, hard target updates every 1600 episodes or 400
    algo: vdn
    prompt: none
    task: spread-10
    seeds: [0, 1, 2]
    param: target_update_interval
    values: [1600, 400]
  updates:
    title: VDN at width 128 with 3-step returns, one or two gradient steps per update
    algo: vdn
    prompt: none
    task: spread-10
    seeds: [0, 1, 2]
    param: gradient_steps
    values: [1, 2]

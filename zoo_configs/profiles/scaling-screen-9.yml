# The ninth stage of the plain-learner screen at scale (stages 1-8: scaling-screen*.yml): exploration and step
# size over stage 7's best row (VDN at width 128 with 3-step returns) on spread-10, seeds 0-2, 300k env steps.
#   marl bench --profile scaling-screen-9 --results results/scaling-screen-9 --jobs 2
#   marl report results/scaling-screen-9
#
# Plan, fixed after stage 8 and the 1M QMIX run on seeds 3-5 (scaling-confirm-qmix.yml), before any run of
# this one. Two settings that moved learners elsewhere and were never tried at width 128:
# - epsilon annealed over 200k steps instead of 50k. At width 64 it lifted QMIX from -612 +- 59 to -526 +- 19
#   at 300k (stage 2), the second-largest gain of that stage. Hypothesis: ten agents acting at epsilon 0.05
#   after 50k steps explore too little of the joint space for the learner to find a route per agent.
# - learning rate 1e-3 instead of 5e-4. On spread-3 it cut the gradient steps to the wall-clock threshold by a
#   third (docs/performance.md); on spread-10 with two gradient steps it moved VDN within its spread (stage 6).
# The main grid is stage 7's 3-step row: its runs are copied in from results/scaling-screen-7 (same settings).
# Rule: a row that beats the main grid (-456.5 +- 8.7) by more than the larger seed std is the candidate for a
# confirmation at 1M on seeds 6-8 (never run).
name: scaling-screen-9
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

ablations:
  exploration:
    title: VDN at width 128 with 3-step returns, epsilon annealed over 50k or 200k steps
    algo: vdn
    prompt: none
    task: spread-10
    seeds: [0, 1, 2]
    param: epsilon_anneal_time
    values: [50000, 200000]
  step_size:
    title: VDN at width 128 with 3-step returns, learning rate 5e-4 or 1e-3
    algo: vdn
    prompt: none
    task: spread-10
    seeds: [0, 1, 2]
    param: learning_rate
    values: [0.0005, 0.001]

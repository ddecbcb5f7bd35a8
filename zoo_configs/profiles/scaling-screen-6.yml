# The sixth stage of the plain-learner screen at scale (stages 1-5: scaling-screen*.yml): width with more updates
# on spread-10, seeds 0-2, 300k env steps, the `scaling` profile's settings otherwise.
#   marl bench --profile scaling-screen-6 --results results/scaling-screen-6 --jobs 2
#   marl report results/scaling-screen-6
#
# Plan, fixed after stage 5 and before any run of this one: at width 128, VDN ends at -425 +- 15 at 1M (37 % of
# the way from random to the heuristic) and is still improving, with 5,000 updates in those 1M steps (one per 8
# episodes of 8 envs), an eighth of what epymarl's one-env runner gives. Stage 1's extra updates did not help
# QMIX at width 64, which did not learn at all; at width 128 the learners do learn, slowly. Hypothesis: at width
# 128 the number of updates binds, so twice the gradient steps per update (and, as a cheaper way to the same
# end, a larger step) learn faster. Rows: VDN and QMIX at width 128 with gradient_steps 2 (the main grid), and
# VDN with a learning rate of 1e-3 on top. Reference: stage 4's VDN at width 128 with one gradient step,
# -490 +- 10 at 300k (same seeds, settings and code; stage 5 repeated it to the digit).
# Decision rule: the row with the best seed mean at 300k goes to 1M on seeds 3-5 (never run), provided it
# beats -490 by more than the larger of the two rows' seed std; otherwise stage 5's row does.
name: scaling-screen-6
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
  hidden_dim: 128                # stages 2 and 4: the width that moved QMIX and VDN
  gradient_steps: 2

ablations:
  learning_rate:
    title: VDN at width 128 with 2 gradient steps, learning rate 5e-4 (epymarl) or twice it
    algo: vdn
    prompt: none
    task: spread-10
    seeds: [0, 1, 2]
    param: learning_rate
    values: [5.0e-4, 1.0e-3]

# The fourth stage of the plain-learner screen at scale (stages 1-3: scaling-screen*.yml): VDN on spread-10, seeds
# 0-2, 300k env steps, the `scaling` profile's settings.
#   marl bench --profile scaling-screen-4 --results results/scaling-screen-4 --jobs 2
#   marl report results/scaling-screen-4
#
# Plan, fixed after stages 1-3 and before any run of this one: stages 1-3 ran QMIX and IQL only. IQL (-504 +- 4 at
# 300k) beat QMIX (-612 +- 59) and QMIX with a 2x wider agent network reached IQL's level. Hypothesis: with ten
# agents, QMIX's state-conditioned mixer makes each agent's credit noisier than a plain sum does, so VDN (the sum,
# no mixer) learns at least as well as IQL, and width helps it as it helped QMIX. Rows: VDN at hidden_dim 64 (the
# zoo config's) and 128. Seeds 3-5 stay unseen.
name: scaling-screen-4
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

ablations:
  width:
    title: VDN, agent network width 64 (the zoo config's) or 128
    algo: vdn
    prompt: none
    task: spread-10
    seeds: [0, 1, 2]
    param: hidden_dim
    values: [64, 128]

# The third stage of the plain-learner screen at scale (stages 1 and 2: scaling-screen.yml, scaling-screen-2.yml):
# spread-10, seeds 0-2, 300k env steps, the `scaling` profile's settings, one change per row.
#   marl bench --profile scaling-screen-3 --results results/scaling-screen-3 --jobs 2
#   marl report results/scaling-screen-3
#
# Plan, fixed after reading stage 1 and the first runs of stage 2 (hidden_dim 128), before any run of this one:
# the convention a learner has to find on spread-N is per agent (agent i to landmark i: 57 % of the way from random
# to the matching heuristic on spread-10, results/scaling-screen/fixed_assignment.py). With one network shared by
# all agents, that needs the network to route each agent's id one-hot to its own landmark slot; with a network per
# agent (epymarl's non-shared agents, share_agent_network false) it needs nothing of the sort. Hypothesis: without
# sharing, QMIX and IQL learn the convention on spread-10 where shared networks stay at random.
# The main grid's six runs are stage 1's own, copied in (same code path, seeds and settings).
name: scaling-screen-3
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
  sharing_qmix:
    title: QMIX, one agent network shared by all agents (pymarl) or one per agent (epymarl's non-shared)
    algo: qmix
    prompt: none
    task: spread-10
    seeds: [0, 1, 2]
    param: share_agent_network
    values: [true, false]
  sharing_iql:
    title: IQL, one agent network shared by all agents (pymarl) or one per agent (epymarl's non-shared)
    algo: iql
    prompt: none
    task: spread-10
    seeds: [0, 1, 2]
    param: share_agent_network
    values: [true, false]

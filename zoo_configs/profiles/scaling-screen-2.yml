# The second stage of the plain-learner screen at scale (the first: zoo_configs/profiles/scaling-screen.yml):
# spread-10, seeds 0-2, 300k env steps, the `scaling` profile's settings, one change per row.
#   marl bench --profile scaling-screen-2 --results results/scaling-screen-2 --jobs 2
#   marl report results/scaling-screen-2
#
# Plan, fixed after reading the first stage (no row of it ends above random, -536, by more than its seeds'
# spread) and before any run of this one:
# - A hand-written convention shows what a decentralised learner has to find: agent i always steering to
#   landmark i (both are in fixed slots of every observation) scores -368 on spread-10 (100 episodes), 54 % of
#   the way from random to the matching heuristic (-227); results/scaling-screen/fixed_assignment.py. Learning it
#   needs the agent network to tie its id input to one landmark slot, so the first hypothesis is capacity:
#   hidden_dim 128 and 256 (epymarl's default is 64).
# - The second is exploration: epsilon annealed over 200k steps instead of 50k (the convention is rarely played
#   by chance, and every greedy row of stage 1 was worse than random at some evaluation).
# - The main grid's six runs (QMIX and IQL as in stage 1) are stage 1's own, copied in: same code path, seeds
#   and settings.
# - IQL, the best main row of stage 1 (-504 ± 4 at 300k against QMIX's -612 ± 59, std over seeds), with hidden_dim 128.
name: scaling-screen-2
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
  capacity:
    title: GRU width of the agent network (epymarl's 64, then 2x and 4x)
    algo: qmix
    prompt: none
    task: spread-10
    seeds: [0, 1, 2]
    param: hidden_dim
    values: [64, 128, 256]
  exploration:
    title: Epsilon annealed from 1 to 0.05 over 50k (epymarl) or 200k env steps
    algo: qmix
    prompt: none
    task: spread-10
    seeds: [0, 1, 2]
    param: epsilon_anneal_time
    values: [50000, 200000]
  iql_capacity:
    title: IQL's GRU width, 64 or 128
    algo: iql
    prompt: none
    task: spread-10
    seeds: [0, 1, 2]
    param: hidden_dim
    values: [64, 128]

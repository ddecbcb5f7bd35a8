# The `lbf` profile: plain and prompted QMIX and IQL on Level-Based Foraging (docs/tasks.md), sparse rewards
# where exploration is the bottleneck.
#   marl bench --profile lbf --results results/lbf --jobs 2
#   marl report results/lbf --out docs/lbf.md
# lbf-8x8-2p-2f-coop needs both agents on an item at once; lbf-2s-8x8-2p-2f-coop is the same with 2-cell sight;
# lbf-10x10-3p-3f has three agents of whom any able pair may load. Plain and prompted runs of one algorithm share
# every hyperparameter of zoo_configs/<algo>.yml (only `--prompt` and its prompt_config differ).
name: lbf
budget: 1000000               # env steps per run: the epymarl comparison's budget (at least 1M steps)
seeds: [0, 1, 2]
algos: [qmix, iql]
prompts: [none, tree]
tasks: [lbf-8x8-2p-2f-coop, lbf-2s-8x8-2p-2f-coop, lbf-10x10-3p-3f]
eval_freq: 20000              # 50 points over the budget
eval_episodes: 20             # at least 20 episodes per point, as the other profiles
save_freq: 100000             # checkpoint every 100k steps, so an interrupted run resumes
report_steps: [100000, 250000, 500000, 1000000]
random_episodes: 200          # uniform-random policy episodes per task, the 0 % mark of steps-to-threshold

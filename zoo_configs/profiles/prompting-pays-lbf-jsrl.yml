# Jump-Start RL's own recipe on lbf-8x8-2p-2f-coop: the hand-over step drawn uniformly from 0..T each episode
# (rollin: random, the screen's row) and, as JSRL trains, the guide's prefix kept out of the TD loss
# (prefix_in_td: false: those steps are stored, the tree and the pool see them, the learner learns only from the
# steps it chose). Over `ours`; everything else is the prompting-pays-lbf screen's (QMIX, 100k env steps, seeds
# 0-2). The plain rows and the prefix_in_td true rows are the screen's plain and rollin random runs (the same
# commands; copied, not rerun).
#   marl bench --profile prompting-pays-lbf-jsrl --results results/prompting-pays-lbf-jsrl --jobs 2
# Plan fixed from the screen's logged relay steps (the paper's switch almost never relays on LBF), before its
# rollin row had finished.
name: prompting-pays-lbf-jsrl
budget: 100000
seeds: [0, 1, 2]
algos: [qmix]
prompts: [none, tree]
tasks: [lbf-8x8-2p-2f-coop]
eval_freq: 5000
eval_episodes: 20
save_freq: 25000
report_steps: [25000, 50000, 75000, 100000]
random_episodes: 200
params:
  prompt_config.preset: ours
  prompt_config.rollin: random

ablations:
  prefix_in_td:
    title: JSRL, the guide's prefix in the TD loss (true) or out of it (false)
    algo: qmix
    prompt: tree
    task: lbf-8x8-2p-2f-coop
    seeds: [0, 1, 2]
    param: prompt_config.prefix_in_td
    values: [true, false]

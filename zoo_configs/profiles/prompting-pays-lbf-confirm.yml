# Confirmation on seeds never looked at (3-7) of the one row of the LBF screens that ended above plain QMIX on the
# screening seeds 0-2: the "prior data only" row of prompting-pays-lbf-prior (prompt_config.prompt_data: best,
# prompt_share: 0.0 over `ours`: the predictor never acts; half of every batch is drawn from the 400 best stored
# episodes by discounted return). Plain QMIX beside it on the same seeds; the screen's schedule otherwise (100k env
# steps, 20 evaluation episodes every 5k).
#   marl bench --profile prompting-pays-lbf-confirm --results results/prompting-pays-lbf-confirm --jobs 2
#   marl report results/prompting-pays-lbf-confirm
# Fixed before any run on these seeds started. The acceptance to judge it by (the prompting issue's): the row
# reaches the report's threshold (90 % of the way from random to the better final seed mean) in at most half the
# env steps of plain QMIX, and ends no worse. Plain here is untuned (no `marl tune` was run for either side).
name: prompting-pays-lbf-confirm
budget: 100000
seeds: [3, 4, 5, 6, 7]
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
  prompt_config.prompt_data: best
  prompt_config.prompt_share: 0.0

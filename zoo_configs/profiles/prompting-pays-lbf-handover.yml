# The hand-over on lbf-8x8-2p-2f-coop. In the prompting-pays-lbf screen the paper's switch (cosine distance of
# raw observations, threshold 0.1) almost never relays: `ours` and the paper preset logged a prompted-step ratio
# of 0.83-1.0 and a relay step of 42-50 of the 50 (LBF's observations are small integers dominated by the items'
# fixed coordinates, so a wrong prediction is still cosine-close), and the learner's greedy actions are never
# executed in training. This row swaps in our calibrated switch (switch_distance: calibrated, the prediction
# error scaled per feature against the switch_quantile of its held-out errors) over `ours`; everything else is
# the screen's (QMIX, 100k env steps, seeds 0-2, 20 evaluation episodes every 5k). The plain and `ours` rows are
# the screen's runs (the same commands; copied, not rerun).
#   marl bench --profile prompting-pays-lbf-handover --results results/prompting-pays-lbf-handover --jobs 2
# Plan fixed from the screen's logged relay steps, before its rollin, value_bound, margin_loss and prompt_share
# rows had finished.
name: prompting-pays-lbf-handover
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

ablations:
  switch_distance:
    title: The paper's cosine switch or our calibrated one (scaled prediction error, held-out quantile)
    algo: qmix
    prompt: tree
    task: lbf-8x8-2p-2f-coop
    seeds: [0, 1, 2]
    param: prompt_config.switch_distance
    values: [cosine, calibrated]

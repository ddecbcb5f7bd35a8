# "Better data or better exploration?" on lbf-8x8-2p-2f-coop: the prompting-pays-lbf screen's schedule (QMIX,
# 100k env steps, seeds 0-2), with every batch drawing half of its episodes from the 400 best stored episodes by
# discounted return (prompt_config.prompt_data: best, the episodes the tree is built from), over the `ours` preset:
# - the main tree rows: the predictor acts as in `ours` (prompt_share 1.0) and the batches oversample the best;
# - the ablation's prompt_share 0.0: the predictor never acts, so the only change from plain QMIX is the data the
#   batches draw (RLPD with the learner's own best episodes as the prior data: the "prior data only" row).
# The plain rows are the screen's runs (the same commands; copied, not rerun).
#   marl bench --profile prompting-pays-lbf-prior --results results/prompting-pays-lbf-prior --jobs 2 --keep-replays
#   marl report results/prompting-pays-lbf-prior
# Plan fixed before any of its runs started, after the screen's 3 plain runs had finished (0.12, 0.15, 0.05 at
# 100k) and before its other rows were read; untuned values (prior_ratio 0.5 as RLPD, build_trajectories 400).
name: prompting-pays-lbf-prior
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
  prompt_config.prompt_data: best

ablations:
  prompt_share:
    title: The predictor acting (prompt_share 1.0) or never acting (0.0), the batches half from the best episodes
    algo: qmix
    prompt: tree
    task: lbf-8x8-2p-2f-coop
    seeds: [0, 1, 2]
    param: prompt_config.prompt_share
    values: [1.0, 0.0]

# The first screen of "prompting that pays": QMIX on two exploration-bound tasks, 25k steps, screening seeds
# 0-2 (seeds 3-7 are kept for confirmation and were not run). Every row is one mechanism switched on over the
# `ours` preset (prompt_style: greedy), everything else the zoo config's (zoo_configs/qmix.yml).
#   marl bench --profile prompting-pays-screen --results results/prompting-pays-screen --jobs 2 --keep-replays
#   marl report results/prompting-pays-screen
#
# Plan, fixed before any run of this screen started (timing runs only: 10k steps of seed 0, 2 jobs on the shared
# 2-core machine, 2.4-2.9 CPU s per 1k steps prompted, 1.9 plain; about 8.5 s of wall-clock per 1k steps with 2
# jobs side by side under the other jobs' load):
# Stage 1:
# - Tasks: tag-3 (predators rewarded only on a catch) and spread-3-sparse (1 per fully covered step), the two
#   exploration-bound tasks; spread-3-fixed, spread-3 (the "nothing is harmed" check) and LBF did not fit.
# - Rows (per task; the ablations alternate tasks so that a cut-off run loses a mechanism on both, not a task):
#   plain QMIX; tree `ours`; + prompt_data separate (prior_ratio 0.5); + margin_loss 1.0 (DQfD's weight,
#   margin 0.8, n_step 1); + rollin random (prefix_in_td stays true: one mechanism per row);
#   + value_bound 1.0 (the TD loss's weight; untuned). The `paper` preset row and a tuned-plain row did not fit.
# - One budget, 25k env steps; greedy evaluation, 20 episodes every 2.5k steps; report at 5k/10k/15k/25k.
# - The threshold is the report's: 90 % of the way from the random policy to the better of plain and the row's
#   final seed-mean return. A 3-seed screen: a row that looks better is a candidate for seeds 3-7, nothing more.
# - Stage 2, added at 02:50 UTC when the first plain runs finished faster than timed (3 s per 1k steps), before
#   any evaluation of the screen was looked at; run after stage 1 in plan order and cut at 04:05 UTC (reported
#   as partial then): plain and `ours` on spread-3-fixed and spread-3 (the main grid's two new tasks), the `paper`
#   preset on tag-3 and spread-3-sparse, then the four mechanisms on spread-3-fixed.
name: prompting-pays-screen
budget: 25000
seeds: [0, 1, 2]
algos: [qmix]
prompts: [none, tree]
tasks: [tag-3, spread-3-sparse, spread-3-fixed, spread-3]
eval_freq: 2500
eval_episodes: 20
save_freq: 5000
report_steps: [5000, 10000, 15000, 25000]
random_episodes: 200
params:
  prompt_config.preset: ours   # the main grid's tree runs are `ours`; plain runs ignore prompt_config

ablations:
  prompt_data_tag:
    title: RLPD, prompted episodes in their own buffer, half of every batch (tag-3)
    algo: qmix
    prompt: tree
    task: tag-3
    seeds: [0, 1, 2]
    param: prompt_config.prompt_data
    values: [replay, separate]
  prompt_data_sparse:
    title: RLPD, prompted episodes in their own buffer, half of every batch (spread-3-sparse)
    algo: qmix
    prompt: tree
    task: spread-3-sparse
    seeds: [0, 1, 2]
    param: prompt_config.prompt_data
    values: [replay, separate]
  margin_loss_tag:
    title: DQfD large-margin loss on the predictor's actions, weight 1.0 (tag-3)
    algo: qmix
    prompt: tree
    task: tag-3
    seeds: [0, 1, 2]
    param: prompt_config.margin_loss
    values: [0.0, 1.0]
  margin_loss_sparse:
    title: DQfD large-margin loss on the predictor's actions, weight 1.0 (spread-3-sparse)
    algo: qmix
    prompt: tree
    task: spread-3-sparse
    seeds: [0, 1, 2]
    param: prompt_config.margin_loss
    values: [0.0, 1.0]
  rollin_tag:
    title: JSRL roll-in, hand-over step drawn uniformly from 0..T (tag-3)
    algo: qmix
    prompt: tree
    task: tag-3
    seeds: [0, 1, 2]
    param: prompt_config.rollin
    values: [switch, random]
  rollin_sparse:
    title: JSRL roll-in, hand-over step drawn uniformly from 0..T (spread-3-sparse)
    algo: qmix
    prompt: tree
    task: spread-3-sparse
    seeds: [0, 1, 2]
    param: prompt_config.rollin
    values: [switch, random]
  value_bound_tag:
    title: Episodic-memory lower bound on Q_tot from the tree's best returns, weight 1.0 (tag-3)
    algo: qmix
    prompt: tree
    task: tag-3
    seeds: [0, 1, 2]
    param: prompt_config.value_bound
    values: [0.0, 1.0]
  value_bound_sparse:
    title: Episodic-memory lower bound on Q_tot from the tree's best returns, weight 1.0 (spread-3-sparse)
    algo: qmix
    prompt: tree
    task: spread-3-sparse
    seeds: [0, 1, 2]
    param: prompt_config.value_bound
    values: [0.0, 1.0]
  # stage 2
  preset_tag:
    title: The paper's preset (the predictor's whole prefix) against ours (tag-3)
    algo: qmix
    prompt: tree
    task: tag-3
    seeds: [0, 1, 2]
    param: prompt_config.preset
    values: [ours, paper]
  preset_sparse:
    title: The paper's preset (the predictor's whole prefix) against ours (spread-3-sparse)
    algo: qmix
    prompt: tree
    task: spread-3-sparse
    seeds: [0, 1, 2]
    param: prompt_config.preset
    values: [ours, paper]
  prompt_data_fixed:
    title: RLPD, prompted episodes in their own buffer, half of every batch (spread-3-fixed)
    algo: qmix
    prompt: tree
    task: spread-3-fixed
    seeds: [0, 1, 2]
    param: prompt_config.prompt_data
    values: [replay, separate]
  margin_loss_fixed:
    title: DQfD large-margin loss on the predictor's actions, weight 1.0 (spread-3-fixed)
    algo: qmix
    prompt: tree
    task: spread-3-fixed
    seeds: [0, 1, 2]
    param: prompt_config.margin_loss
    values: [0.0, 1.0]
  rollin_fixed:
    title: JSRL roll-in, hand-over step drawn uniformly from 0..T (spread-3-fixed)
    algo: qmix
    prompt: tree
    task: spread-3-fixed
    seeds: [0, 1, 2]
    param: prompt_config.rollin
    values: [switch, random]
  value_bound_fixed:
    title: Episodic-memory lower bound on Q_tot from the tree's best returns, weight 1.0 (spread-3-fixed)
    algo: qmix
    prompt: tree
    task: spread-3-fixed
    seeds: [0, 1, 2]
    param: prompt_config.value_bound
    values: [0.0, 1.0]

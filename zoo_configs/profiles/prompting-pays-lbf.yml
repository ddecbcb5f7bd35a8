# "Prompting that pays" on Level-Based Foraging: QMIX on lbf-8x8-2p-2f-coop (both agents must load each item at
# once; the team is rewarded only on a load), 100k env steps, screening seeds 0-2 (seeds 3-7 are kept for the
# confirmation). Every ablation row is one mechanism switched on over the `ours` preset (prompt_style: greedy),
# everything else the zoo config's (zoo_configs/qmix.yml: epymarl's values; the tree 50 steps deep).
#   marl bench --profile prompting-pays-lbf --results results/prompting-pays-lbf --jobs 2
#   marl report results/prompting-pays-lbf
#
# Plan, fixed before any run of this screen started. Timing probe only: plain QMIX, seed 0, 100k steps on the
# quiet machine took 1.4 s of wall-clock per 1k steps and its greedy return rose slowly (0 until 25k, 0.2 at 70k
# and 90k, of at most 1.0): plain QMIX learns this task within the budget, but slowly, the room for prompting to
# be faster. The probe's seed-0 run is not part of this set (the plain rows are run here).
# - Rows: plain QMIX; tree `ours`; the `paper` preset; `ours` + prompt_data separate (prior_ratio 0.5);
#   + margin_loss 1.0 (DQfD: margin 0.8, n_step 1); + rollin random (prefix_in_td true); + value_bound 1.0;
#   + prompt_share 0.5 (half of the episodes prompted). The same values as the MPE screen, untuned.
# - One budget, 100k env steps; greedy evaluation of the utility network (no predictor), 20 episodes every
#   5k steps; report at 25k/50k/75k/100k.
# - The threshold is the report's: 90 % of the way from the random policy to the better of plain and the row's
#   final seed-mean return. A 3-seed screen: a row that looks better is a candidate for seeds 3-7, nothing more.
name: prompting-pays-lbf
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
  prompt_config.preset: ours   # the main grid's tree runs are `ours`; plain runs ignore prompt_config

ablations:
  preset:
    title: The paper's preset (the predictor's whole prefix) against ours
    algo: qmix
    prompt: tree
    task: lbf-8x8-2p-2f-coop
    seeds: [0, 1, 2]
    param: prompt_config.preset
    values: [ours, paper]
  prompt_data:
    title: RLPD, prompted episodes in their own buffer, half of every batch
    algo: qmix
    prompt: tree
    task: lbf-8x8-2p-2f-coop
    seeds: [0, 1, 2]
    param: prompt_config.prompt_data
    values: [replay, separate]
  margin_loss:
    title: DQfD large-margin loss on the predictor's actions, weight 1.0
    algo: qmix
    prompt: tree
    task: lbf-8x8-2p-2f-coop
    seeds: [0, 1, 2]
    param: prompt_config.margin_loss
    values: [0.0, 1.0]
  rollin:
    title: JSRL roll-in, hand-over step drawn uniformly from 0..T
    algo: qmix
    prompt: tree
    task: lbf-8x8-2p-2f-coop
    seeds: [0, 1, 2]
    param: prompt_config.rollin
    values: [switch, random]
  value_bound:
    title: Episodic-memory lower bound on Q_tot from the tree's best returns, weight 1.0
    algo: qmix
    prompt: tree
    task: lbf-8x8-2p-2f-coop
    seeds: [0, 1, 2]
    param: prompt_config.value_bound
    values: [0.0, 1.0]
  prompt_share:
    title: Share of the episodes that start under the predictor, 1.0 (ours) or 0.5
    algo: qmix
    prompt: tree
    task: lbf-8x8-2p-2f-coop
    seeds: [0, 1, 2]
    param: prompt_config.prompt_share
    values: [1.0, 0.5]

# RLPD's split needs episodes of the learner's own: with the `ours` preset (prompt_share 1.0) the predictor is in
# control at the start of every episode after the warm-up, so with `prompt_data: separate` 95 % of the episodes go
# to the prompted buffer and the learner's own buffer keeps little beyond the warm-up's
# (results/prompting-pays-separate). Here half of the episodes are prompted (prompt_share 0.5), the other half are
# the learner's epsilon-greedy ones, each kind in its own buffer, half of every batch. Same tasks, seeds (0-2),
# budget and schedule as the prompting-pays screen; QMIX, `ours` + separate.
#   marl bench --profile prompting-pays-share --results results/prompting-pays-share --jobs 2
#   marl report results/prompting-pays-share
name: prompting-pays-share
budget: 25000
seeds: [0, 1, 2]
algos: [qmix]
prompts: [tree]
tasks: [tag-3, spread-3-sparse, spread-3-fixed]
eval_freq: 2500
eval_episodes: 20
save_freq: 5000
report_steps: [5000, 10000, 15000, 25000]
random_episodes: 200
params:
  prompt_config.preset: ours
  prompt_config.prompt_data: separate

ablations:
  share_tag:
    title: Share of prompted episodes with separate buffers, 1.0 (ours) or 0.5 (tag-3)
    algo: qmix
    prompt: tree
    task: tag-3
    seeds: [0, 1, 2]
    param: prompt_config.prompt_share
    values: [1.0, 0.5]
  share_sparse:
    title: Share of prompted episodes with separate buffers, 1.0 (ours) or 0.5 (spread-3-sparse)
    algo: qmix
    prompt: tree
    task: spread-3-sparse
    seeds: [0, 1, 2]
    param: prompt_config.prompt_share
    values: [1.0, 0.5]
  share_fixed:
    title: Share of prompted episodes with separate buffers, 1.0 (ours) or 0.5 (spread-3-fixed)
    algo: qmix
    prompt: tree
    task: spread-3-fixed
    seeds: [0, 1, 2]
    param: prompt_config.prompt_share
    values: [1.0, 0.5]

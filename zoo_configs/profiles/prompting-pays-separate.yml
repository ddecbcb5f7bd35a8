# The prompting-pays screen's `prompt_data: separate` rows again, after a fix: until then the MCT2 callback read
# only the learner's own buffer, so with `separate` the tree never took in a prompted episode and its rebuilds
# ranked the epsilon-greedy episodes alone. Same tasks, seeds (0-2), budget and schedule as the first screen
# (zoo_configs/profiles/prompting-pays-screen.yml); QMIX, the `ours` preset.
#   marl bench --profile prompting-pays-separate --results results/prompting-pays-separate --jobs 2
#   marl report results/prompting-pays-separate
#
# The plain and `ours` (prompt_data: replay) runs are the first screen's own, copied into this results set:
# the fix changes no step of their training (one buffer: the callback reads it as before; a replay check of
# `paper` and `ours` QMIX and PromptedDRQN gives bit-identical weights before and after it), only which of
# their logged figures count as prompted returns.
name: prompting-pays-separate
budget: 25000
seeds: [0, 1, 2]
algos: [qmix]
prompts: [none, tree]
tasks: [tag-3, spread-3-sparse, spread-3-fixed]
eval_freq: 2500
eval_episodes: 20
save_freq: 5000
report_steps: [5000, 10000, 15000, 25000]
random_episodes: 200
params:
  prompt_config.preset: ours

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
  prompt_data_fixed:
    title: RLPD, prompted episodes in their own buffer, half of every batch (spread-3-fixed)
    algo: qmix
    prompt: tree
    task: spread-3-fixed
    seeds: [0, 1, 2]
    param: prompt_config.prompt_data
    values: [replay, separate]

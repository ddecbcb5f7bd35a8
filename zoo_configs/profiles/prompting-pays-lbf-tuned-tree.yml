# Confirmation of the tuned rows (results/prompting-pays-lbf-tuned/plan.md, fixed before any trial ran): tuned prompted QMIX (tree)
# with the best trial of its `marl tune` study (zoo_configs/tuned-lbf-tree/qmix.yml), on seeds 8-12, which no LBF results
# set had used, 100k env steps, 20 greedy evaluation episodes every 5k.
#   marl bench --profile prompting-pays-lbf-tuned-tree --results results/prompting-pays-lbf-tuned/tree --jobs 2
#   python results/prompting-pays-lbf-tuned/compare.py ...  (the command is in that script's docstring)
name: prompting-pays-lbf-tuned-tree
budget: 100000
seeds: [8, 9, 10, 11, 12]
algos: [qmix]
prompts: [tree]
tasks: [lbf-8x8-2p-2f-coop]
eval_freq: 5000
eval_episodes: 20
save_freq: 25000
report_steps: [25000, 50000, 75000, 100000]
random_episodes: 200
conf: tuned-lbf-tree

# The row added to the plan at 10:40 UTC (before any confirmation run): the same configuration without the value
# bound, to tell the tree's bound apart from the learner hyperparameters the study found.
ablations:
  value_bound:
    title: The tuned configuration with its episodic-memory value bound (0.1) or without it (0)
    algo: qmix
    prompt: tree
    task: lbf-8x8-2p-2f-coop
    seeds: [8, 9, 10, 11, 12]
    param: prompt_config.value_bound
    values: [0.1, 0.0]

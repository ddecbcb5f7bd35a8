# Confirmation of the tuned rows (results/prompting-pays-lbf-tuned/plan.md, fixed before any trial ran): tuned plain QMIX
# with the best trial of its `marl tune` study (zoo_configs/tuned-lbf-plain/qmix.yml), on seeds 8-12, which no LBF results
# set had used, 100k env steps, 20 greedy evaluation episodes every 5k.
#   marl bench --profile prompting-pays-lbf-tuned-plain --results results/prompting-pays-lbf-tuned/plain --jobs 2
#   python results/prompting-pays-lbf-tuned/compare.py ...  (the command is in that script's docstring)
name: prompting-pays-lbf-tuned-plain
budget: 100000
seeds: [8, 9, 10, 11, 12]
algos: [qmix]
prompts: [none]
tasks: [lbf-8x8-2p-2f-coop]
eval_freq: 5000
eval_episodes: 20
save_freq: 25000
report_steps: [25000, 50000, 75000, 100000]
random_episodes: 200
conf: tuned-lbf-plain

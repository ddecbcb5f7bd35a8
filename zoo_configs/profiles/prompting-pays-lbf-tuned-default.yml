# Beside the tuned rows (results/prompting-pays-lbf-tuned/plan.md, fixed before any trial ran): the untuned plain
# QMIX (zoo_configs/qmix.yml, epymarl's values) on the tuned rows' seeds 8-12, for what tuning bought; 100k env
# steps, 20 greedy evaluation episodes every 5k.
#   marl bench --profile prompting-pays-lbf-tuned-default --results results/prompting-pays-lbf-tuned/default --jobs 2
name: prompting-pays-lbf-tuned-default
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

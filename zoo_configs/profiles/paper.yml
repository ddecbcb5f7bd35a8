# The `paper` profile: the paper's full grid (Tables 1-2, Fig. 4) and its ablations, for a bigger machine.
#   marl bench --profile paper --results results/paper --jobs <cores>
#   marl report results/paper
# 5 seeds x 800k steps as in the paper. Same hyperparameters for plain and prompted runs (zoo_configs/<algo>.yml).
name: paper
budget: 800000                # the paper's x axis (Fig. 4)
seeds: [0, 1, 2, 3, 4]        # the paper: 5 seeds
algos: [qmix, iql]
prompts: [none, tree, pool]
tasks: [spread-3, tag-3, reference-5]
eval_freq: 10000
eval_episodes: 20
save_freq: 50000
report_steps: [5000, 50000, 300000, 700000, 800000]  # the paper's Table 1-2 columns, plus the budget end
random_episodes: 500

# The paper's single-agent comparison, DRQN vs PromptedDRQN on spread-1 (zoo_configs/drqn.yml), same seeds and budget.
single_agent:
  algos: [drqn]
  prompts: [none, tree, pool]
  tasks: [spread-1]

ablations:
  switch_threshold:
    title: Switch threshold (paper Fig. 8; null = the Eq. 12 schedule, d_start 0.05, d_end 0.2)
    algo: qmix
    prompt: tree
    task: spread-3
    seeds: [0, 1, 2, 3, 4]
    param: prompt_config.switch_threshold
    values: [0.0, 0.1, 0.2, 0.3, 0.4, null]
  sample_width:
    title: Sample width (paper Fig. 14; prune_width 7 <= every width)
    algo: qmix
    prompt: tree
    task: spread-3
    seeds: [0, 1, 2, 3, 4]
    param: prompt_config.sample_width
    values: [10, 15, 20, 25, 30]
  predictor_backbone:
    title: Predictor backbone, GRU vs transformer (paper Fig. 7)
    algo: qmix
    prompt: tree
    task: spread-3
    seeds: [0, 1, 2, 3, 4]
    param: prompt_config.predictor_backbone
    values: [gru, transformer]
  switch_reduction:
    title: Switch over agents, max (paper) vs mean (ours), on reference-5 where max fires after one step
    algo: qmix
    prompt: tree
    task: reference-5
    seeds: [0, 1, 2, 3, 4]
    param: prompt_config.switch_agent_reduction
    values: [max, mean]

# The `smoke` profile: the smallest real grid, for tests/test_bench.py and a first look at the harness.
#   marl bench --profile smoke --results /tmp/smoke --jobs 2
# 1200 steps are 48 episodes of spread-3: the tree is built after 8 and the predictor drives some steps.
name: smoke
budget: 1200
seeds: [0]
algos: [qmix, iql]
prompts: [none, tree]
tasks: [spread-3]
eval_freq: 600
eval_episodes: 20
save_freq: 600
report_steps: [600, 1200]
random_episodes: 100
# Overrides for every run of the profile, plain and prompted alike (prompt_config applies to prompted runs only).
params:
  batch_size: 8                         # learning starts after 8 episodes instead of 32
  prompt_config.warmup_episodes: 8      # build the tree after 8 episodes instead of 40
  prompt_config.predictor_train_interval: 200

single_agent:
  algos: [drqn]
  prompts: [none, tree]
  tasks: [spread-1]

ablations:
  switch_threshold:
    title: Switch threshold (paper Fig. 8)
    algo: qmix
    prompt: tree
    task: spread-3
    seeds: [0]
    param: prompt_config.switch_threshold
    values: [0.1, 0.3]

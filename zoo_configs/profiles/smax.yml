# The `smax` profile (the paper's Fig. 9, SMAC, on JaxMARL's SMAX; `pip install sb3-ctx[smax]`): plain QMIX against
# prompted QMIX, the paper preset (the main grid) and ours (the `preset` ablations), on one easy, one hard and one
# super hard map by SMAC's labels, with SMAX's heuristic enemies. SMAX has no colossus and no medivac, so:
#   1c3s5z (easy)        -> smax-3s5z: the same stalkers and zealots on both sides, without the colossus
#   3s_vs_5z (hard)      -> smax-3s_vs_5z: the paper's map
#   MMM2 (super hard)    -> smax-3s5z_vs_3s6z: SMAC's super hard mixed army one unit short of the enemy, as MMM2
#                           is (MMM2's medivac healing has no SMAX counterpart)
# Hyperparameters: zoo_configs/qmix.yml's smax entries (JaxMARL's QMIX on SMAX). Evaluation logs eval/win_rate.
#   marl bench --profile smax --results results/smax --jobs 2
#   marl report results/smax --out docs/smax.md
name: smax
budget: 500000                # the paper's 500k column; its 1.5M needs `--budget 1500000`
seeds: [0, 1, 2]
algos: [qmix]
prompts: [none, tree]
tasks: [smax-3s5z, smax-3s_vs_5z, smax-3s5z_vs_3s6z]
eval_freq: 10000
eval_episodes: 32             # SMAC's usual 32 test episodes per win-rate point
save_freq: 100000
report_steps: [100000, 250000, 500000]  # the paper's 100k and 500k columns
random_episodes: 200

ablations:
  preset_3s5z:
    title: Prompt preset, the paper's vs ours, on smax-3s5z (stands in for 1c3s5z)
    algo: qmix
    prompt: tree
    task: smax-3s5z
    seeds: [0, 1, 2]
    param: prompt_config.preset
    values: [paper, ours]
  preset_3s_vs_5z:
    title: Prompt preset, the paper's vs ours, on smax-3s_vs_5z
    algo: qmix
    prompt: tree
    task: smax-3s_vs_5z
    seeds: [0, 1, 2]
    param: prompt_config.preset
    values: [paper, ours]
  preset_3s5z_vs_3s6z:
    title: Prompt preset, the paper's vs ours, on smax-3s5z_vs_3s6z (stands in for MMM2)
    algo: qmix
    prompt: tree
    task: smax-3s5z_vs_3s6z
    seeds: [0, 1, 2]
    param: prompt_config.preset
    values: [paper, ours]

# QMIX + tree on lbf-8x8-2p-2f-coop as `marl tune` found it: the best of 16 trials
# of 100k env steps (seed 0), results/prompting-pays-lbf-tuned/tune/tree/best.yml, copied unchanged below
# (every value resolved). Used by the profile prompting-pays-lbf-tuned-tree.
# Its prompt_config.gamma (0.99) is not its gamma (0.95), so its value bound is optimistic, not a lower bound;
# kept as the study ran it so that the results set can be remade (QMIX warns about it; see the LBF tuned reading).
# marl tune: the best of 16 finished trials (trial 10, mean evaluation return 0.271)
# of qmix prompt=tree on lbf-8x8-2p-2f-coop, 100000 steps per trial, seed 0, base marl/zoo_configs/qmix.yml.
#   marl train --algo qmix --env lbf-8x8-2p-2f-coop --prompt tree --conf <this file> [-n STEPS: n_timesteps below is the trials' budget]
lbf-8x8-2p-2f-coop:
  n_timesteps: 100000
  n_envs: 1
  env_backend: vector
  train_every_episodes: null
  learning_starts: 0
  learning_rate: 0.001400574343876061
  batch_size: 32
  buffer_size: 5000
  gamma: 0.95
  epsilon_start: 1.0
  epsilon_finish: 0.05
  epsilon_anneal_time: 25000
  target_update_interval: 100
  tau: null
  double_q: true
  standardise_rewards: true
  hidden_dim: 64
  obs_agent_id: true
  obs_last_action: true
  max_grad_norm: 10.0
  mixing_embed_dim: 32
  hypernet_hidden_dim: 64
  prompt_config:
    n_clusters: 32
    expand_radius_scale: 1.0
    sample_width: 10
    prune_width: 5
    prune_depth: 14
    max_depth: 30
    max_nodes: 20000
    c_ucb: 1.0
    route_noise: none
    route_noise_scale: 0.25
    build_trajectories: 400
    cluster_trajectories: 400
    warmup_episodes: 40
    rebuild_interval: 400
    predictor_train_interval: 100
    n_routes: 32
    predictor_epochs: 4
    predictor_hidden_dim: 64
    predictor_backbone: gru
    predictor_lr: 0.001
    switch_threshold: 0.3939215645462912
    switch_d_start: 0.05
    switch_d_end: 0.2
    switch_agent_reduction: max
    gamma: 0.99
    prompt_share: 0.0
    prompt_style: greedy
    route_ranking: return
    switch_distance: cosine
    switch_quantile: 0.9
    prompt_data: separate
    prior_ratio: 0.5
    margin_loss: 1.0
    margin: 0.8
    n_step: 1
    rollin: switch
    rollin_threshold: null
    rollin_window: 3
    rollin_decrement: 5
    prefix_in_td: true
    value_bound: 0.1
    preset: paper

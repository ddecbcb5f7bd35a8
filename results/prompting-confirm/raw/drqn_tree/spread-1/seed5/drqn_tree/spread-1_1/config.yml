algo: drqn
env: spread-1
prompt: tree
seed: 5
n_timesteps: 50000
eval_freq: 2500
eval_episodes: 20
save_freq: 10000
device: cpu
hyperparameters:
  policy: MlpGruPolicy
  policy_kwargs:
    hidden_dim: 64
  learning_rate: 0.0005
  buffer_size: 125000
  replay_buffer_kwargs:
    max_episode_length: 25
  learning_starts: 800
  batch_size: 32
  sequence_length: 25
  train_freq:
  - 1
  - episode
  gradient_steps: 1
  target_update_interval: 5000
  exploration_initial_eps: 1.0
  exploration_final_eps: 0.05
  exploration_fraction: 0.5
  gamma: 0.99
  max_grad_norm: 10
  double_q: true
  loss: mse
  prompt_config:
    n_clusters: 16
    expand_radius_scale: 1.0
    sample_width: 15
    prune_width: 7
    prune_depth: 13
    max_depth: 25
    max_nodes: 20000
    c_ucb: 1.0
    route_noise: none
    route_noise_scale: 0.25
    build_trajectories: 400
    cluster_trajectories: 400
    warmup_episodes: 40
    rebuild_interval: 400
    predictor_train_interval: 400
    n_routes: 32
    predictor_epochs: 4
    predictor_hidden_dim: 64
    predictor_backbone: gru
    predictor_lr: 0.001
    switch_threshold: 0.1
    switch_d_start: 0.05
    switch_d_end: 0.2
    switch_agent_reduction: max
    gamma: 0.99
    prompt_share: 1.0
    prompt_style: greedy
    route_ranking: return
    switch_distance: cosine
    switch_quantile: 0.9
    preset: ours
conf: zoo_configs/drqn.yml
params:
  prompt_config:
    preset: ours

# marl tune: the best of 16 finished trials (trial 8, mean evaluation return 0.133)
# of qmix prompt=none on lbf-8x8-2p-2f-coop, 100000 steps per trial, seed 0, base marl/zoo_configs/qmix.yml.
#   marl train --algo qmix --env lbf-8x8-2p-2f-coop --prompt none --conf <this file> [-n STEPS: n_timesteps below is the trials' budget]
lbf-8x8-2p-2f-coop:
  n_timesteps: 100000
  n_envs: 1
  env_backend: vector
  train_every_episodes: null
  learning_starts: 0
  learning_rate: 0.0006411663379603705
  batch_size: 64
  buffer_size: 5000
  gamma: 0.95
  epsilon_start: 1.0
  epsilon_finish: 0.05
  epsilon_anneal_time: 25000
  target_update_interval: 200
  tau: null
  double_q: true
  standardise_rewards: true
  hidden_dim: 128
  obs_agent_id: true
  obs_last_action: true
  max_grad_norm: 10.0
  mixing_embed_dim: 32
  hypernet_hidden_dim: 64

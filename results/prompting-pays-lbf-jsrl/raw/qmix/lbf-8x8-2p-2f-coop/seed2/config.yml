algo: qmix
env: lbf-8x8-2p-2f-coop
prompt: none
seed: 2
n_timesteps: 100000
eval_freq: 5000
eval_episodes: 20
save_freq: 25000
device: cpu
hyperparameters:
  n_envs: 1
  env_backend: vector
  train_every_episodes: null
  learning_starts: 0
  learning_rate: 0.0005
  batch_size: 32
  buffer_size: 5000
  gamma: 0.99
  epsilon_start: 1.0
  epsilon_finish: 0.05
  epsilon_anneal_time: 50000
  target_update_interval: 200
  tau: null
  double_q: true
  standardise_rewards: true
  hidden_dim: 64
  obs_agent_id: true
  obs_last_action: true
  max_grad_norm: 10.0
  mixing_embed_dim: 32
  hypernet_hidden_dim: 64
conf: marl/zoo_configs/qmix.yml
params:
  prompt_config:
    preset: ours
  env_backend: vector

algo: drqn
env: spread-1
prompt: none
seed: 4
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
conf: zoo_configs/drqn.yml
params:
  prompt_config:
    preset: ours

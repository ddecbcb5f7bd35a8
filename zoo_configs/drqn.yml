# DRQN and PromptedDRQN hyperparameters in rl-zoo's format: one entry per gymnasium id, keys are the
# constructor arguments plus n_timesteps. `prompt_config` is used only by PromptedDRQN (`marl train --algo drqn
# --prompt tree|pool`): plain and prompted runs share every other hyperparameter. The source of each value is
# named on its line (Table 3 = the paper's Table 3; defaults = docs/paper-choices.md, "Defaults").

# CartPole-v1 with the velocities masked (registered by `import sb3_ctx.drqn`): a POMDP that needs memory.
# Used by the slow test tests/test_drqn.py::test_drqn_learns_masked_cartpole (mean return >= 150 in 100k steps).
CartPoleNoVel-v1:
  n_timesteps: 100000
  policy: MlpGruPolicy
  learning_rate: 1.0e-3           # ours, tuned on CartPoleNoVel-v1 (5e-4, epymarl's, learned slower)
  buffer_size: 500000             # ours: 1000 padded 500-step episodes, the whole 100k-step run
  learning_starts: 1000           # SB3 rl-zoo DQN CartPole-v1
  batch_size: 64                  # ours, tuned on CartPoleNoVel-v1 (sequences of 16 steps, not episodes)
  sequence_length: 16             # ours, tuned on CartPoleNoVel-v1 (24 and 48 were less stable)
  replay_buffer_kwargs:
    burn_in: 4                    # ours: warms the GRU state up before each chunk (R2D2's burn-in)
  train_freq: 4                   # SB3 DQN default
  gradient_steps: 1               # SB3 DQN default
  target_update_interval: 2000    # ours, tuned on CartPoleNoVel-v1 (500 and 1000 were less stable)
  exploration_fraction: 0.1       # SB3 DQN default (epsilon 1 -> final over 10k steps)
  exploration_final_eps: 0.02     # ours, tuned on CartPoleNoVel-v1
  gamma: 0.98                     # ours, tuned on CartPoleNoVel-v1 (0.99 plateaued near 110)
  max_grad_norm: 10               # defaults
  double_q: true                  # defaults
  loss: mse                       # pymarl's squared TD error (ours: steadier than Huber here)

# The single-agent Spread task (`import sb3_ctx.envs`): 25-step episodes, trained pymarl-style on whole episodes.
spread-1:
  n_timesteps: 100000             # ours: the plain learners plateau by ~50k steps on Spread (docs/paper-choices.md)
  policy: MlpGruPolicy
  policy_kwargs:
    hidden_dim: 64                # pymarl/epymarl GRU width (defaults)
  learning_rate: 5.0e-4           # epymarl Adam (defaults)
  buffer_size: 125000             # 5000 episodes of 25 steps (defaults)
  replay_buffer_kwargs:
    max_episode_length: 25        # the Spread episode limit ("Tasks" in docs/paper-choices.md); no TimeLimit in spread-1
  learning_starts: 800            # pymarl: learning starts once the buffer holds a batch of 32 episodes
  batch_size: 32                  # 32 episodes (defaults)
  sequence_length: 25             # whole episodes, as pymarl's episode buffer
  train_freq: [1, episode]        # pymarl: one update after each episode
  gradient_steps: 1               # pymarl
  target_update_interval: 5000    # 200 episodes of 25 steps (defaults)
  exploration_initial_eps: 1.0    # defaults
  exploration_final_eps: 0.05     # defaults
  exploration_fraction: 0.5       # 50k of the 100k steps (defaults: 1.0 -> 0.05 over 50k steps)
  gamma: 0.99                     # defaults
  max_grad_norm: 10               # defaults
  double_q: true                  # defaults
  loss: mse                       # pymarl's squared TD error
  prompt_config:
    switch_threshold: 0.1         # Table 3: minimum observation similarity
    sample_width: 15              # Table 3
    prune_width: 7                # Table 3
    max_depth: 25                 # Table 3 (Spread)
    prune_depth: 13               # Table 3 (Spread)
    predictor_train_interval: 400 # Table 3: sample interval
    warmup_episodes: 40           # ours: 1000 steps of the plain learner before the first tree
    n_routes: 32                  # ours (the paper's K is not given)

# One learning predator against the heuristic prey (docs/paper-choices.md, "Tasks"); the value learner as for spread-1.
tag-1:
  n_timesteps: 100000             # ours: as spread-1
  policy: MlpGruPolicy
  policy_kwargs:
    hidden_dim: 64                # pymarl/epymarl GRU width (defaults)
  learning_rate: 5.0e-4           # epymarl Adam (defaults)
  buffer_size: 125000             # 5000 episodes of 25 steps (defaults)
  replay_buffer_kwargs:
    max_episode_length: 25        # the MPE episode limit ("Tasks" in docs/paper-choices.md); no TimeLimit in tag-1
  learning_starts: 800            # pymarl: learning starts once the buffer holds a batch of 32 episodes
  batch_size: 32                  # 32 episodes (defaults)
  sequence_length: 25             # whole episodes, as pymarl's episode buffer
  train_freq: [1, episode]        # pymarl: one update after each episode
  gradient_steps: 1               # pymarl
  target_update_interval: 5000    # 200 episodes of 25 steps (defaults)
  exploration_initial_eps: 1.0    # defaults
  exploration_final_eps: 0.05     # defaults
  exploration_fraction: 0.5       # 50k of the 100k steps (defaults: 1.0 -> 0.05 over 50k steps)
  gamma: 0.99                     # defaults
  max_grad_norm: 10               # defaults
  double_q: true                  # defaults
  loss: mse                       # pymarl's squared TD error
  prompt_config:
    switch_threshold: 0.1         # Table 3: minimum observation similarity
    sample_width: 15              # Table 3
    prune_width: 7                # Table 3
    max_depth: 20                 # Table 3 (Tag)
    prune_depth: 10               # Table 3 (Tag)
    predictor_train_interval: 400 # Table 3: sample interval
    warmup_episodes: 40           # ours: 1000 steps of the plain learner before the first tree
    n_routes: 32                  # ours (the paper's K is not given)

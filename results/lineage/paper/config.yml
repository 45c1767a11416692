G1Fall-v0:
  algo: fall_ppo
  n_envs: 16
  n_timesteps: 20000000
  vec_env: shared
  policy_kwargs:
    net_arch:
      pi:
      - 256
      - 256
      vf:
      - 256
      - 256
    activation_fn: elu
    log_std_init: -1.0
    use_roa: true
    use_history: true
    latent_dim: 20
    encoder_arch:
    - 64
  ppo:
    learning_rate: 0.0001
    n_steps: 256
    batch_size: 1024
    n_epochs: 5
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    vf_coef: 0.5
    max_grad_norm: 1.0
    target_kl: 0.03
  roa:
    enabled: true
    lambda_start: 0.0
    lambda_end: 0.1
    delay: 0.1
    ramp: 0.4
    adaptation_lr: 0.001
    estimate_every: 20
  lcp:
    enabled: true
    coef: 0.002
    subsample: 1.0
    path: deployed
  recurrent:
    lstm_hidden_size: 256
    n_lstm_layers: 1
    enable_critic_lstm: true
  normalize:
    norm_obs: true
    norm_reward: true
    clip_obs: 10.0
    clip_reward: 10.0
  env:
    episode_seconds: 3.5
    action_scale: 1.0
    pd_gain_scale: 1.0
    leg_gain_scale: 1.0
    crouch: 0.0
    leg_gain_max: 0.0
    hold_window: 0
    walker_bank_seconds: 4.0
    ankle_contact_weight: 0.1
    wrist_contact_weight: 1.0
  reward_weights:
    root_velocity: -1.03125
    critical_contact: -0.02
    body_contact: -0.001
    actuation_impulse: -7.25
    dof_pos_limits: -29.0
    torque_limits: -24.65
    torques: -0.0029
    action_rate: -0.006666666666666666
    dof_acc: -0.0002
  break_reward_weights: {}
  curriculum:
    enabled: true
    progress_fraction: 0.5
    break_prob: 0.5
    push_duration:
    - 0.05
    - 0.15
    push_force:
    - 150.0
    - 850.0
    event_time:
    - 0.1
    - 0.4
    walk_start_prob: 0.5
    late_takeover_prob: 0.0
    late_takeover_max: 1.0
    late_takeover_holder: walker
    friction:
    - 0.5
    - 1.0
    torso_mass_offset:
    - -1.0
    - 2.0
    gain_scale:
    - 0.9
    - 1.1
    latency_steps:
    - 0
    - 2
  train:
    checkpoint_every: 500000
    eval_every: 250000
    eval_rollouts: 4
    torch_threads: 1
    learner_threads: 0
    freeze_normalization: false
    lr_anneal_start: 0

G1Fall-v0:
  n_envs: 4
  n_timesteps: 3500000
  vec_env: dummy
  n_workers: 2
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
    latent_dim: 20
    encoder_arch:
    - 64
  ppo:
    learning_rate: 0.0001
    n_steps: 1024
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
  normalize:
    norm_obs: true
    norm_reward: true
    clip_obs: 10.0
    clip_reward: 10.0
  env:
    episode_seconds: 3.5
    action_scale: 1.0
    pd_gain_scale: 0.3
    walker_bank_seconds: 4.0
  reward_weights:
    root_velocity: -1.03125
    critical_contact: -0.02
    body_contact: -0.001
    actuation_impulse: -7.25
    dof_pos_limits: -29.0
    torque_limits: -24.65
    torques: -0.0029
    action_rate: -0.0066667
    dof_acc: -0.0002
    motion_energy: -5.0
  curriculum:
    enabled: true
    progress_fraction: 0.8
    break_prob: 0.2
    push_duration:
    - 0.1
    - 0.3
    event_time:
    - 0.1
    - 0.4
    walk_start_prob: 0.3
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
    checkpoint_every: 200000
    eval_every: 250000
    eval_rollouts: 1
    torch_threads: 1

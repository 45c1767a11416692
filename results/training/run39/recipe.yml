# Run 39: run 3's recipe (results/lineage/run3/config.yml: ppo.yml with the tuning study's weights) fine-tuned
# from its best model (13,000,000 steps, the push network results/hardest/decision.md picked) to 15,000,000 at
# p = 1, the learning rate annealed from 1e-4 to 0, training seed 1, with env.wrist_contact_weight 3 (the hands' contact
# charged 9x in body_contact). Keys run 3's config predates take today's defaults (lcp.path deployed).
# results/training/run39/selection_rule.md judges runs 39 and 40 together.
G1Fall-v0:
  n_envs: 16
  n_timesteps: 15000000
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
  normalize:
    norm_obs: true
    norm_reward: true
    clip_obs: 10.0
    clip_reward: 10.0
  env:
    episode_seconds: 3.5
    action_scale: 1.0
    pd_gain_scale: 1.0
    leg_gain_scale: 0.1
    crouch: 1.2
    walker_bank_seconds: 4.0
    wrist_contact_weight: 3.0
  reward_weights:
    root_velocity: -2.746434607423857
    critical_contact: -0.006591814004904836
    body_contact: -0.0037880700022810336
    actuation_impulse: -34.58416677344572
    dof_pos_limits: -28.73683146655312
    torque_limits: -3.6981778772595195
    torques: -0.02662617557426229
    action_rate: -0.02482258208567289
    dof_acc: -0.0016029890262695878
    motion_energy: -14.340104915695193
  curriculum:
    enabled: true
    progress_fraction: 0.5
    break_prob: 0.5
    push_duration:
    - 0.05
    - 0.15
    event_time:
    - 0.1
    - 0.4
    walk_start_prob: 0.5
    late_takeover_prob: 0.0
    late_takeover_max: 1.0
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
    lr_final: 0.0
    lr_anneal_start: 13000000

# g1fall training hyperparameters, keyed by env id (rl-zoo3 style). Every key is validated on load; a key left
# out takes its default (g1fall/learn/config.py: the paper's recipe, hyperparams/paper.yml). This file sets them all.
# The recipe of the shipped policy; hyperparams/paper.yml is the paper's (README "Training experiments").
G1Fall-v0:
  algo: fall_ppo                # fall_ppo: FallPPO (ROA, history, LCP) | recurrent_ppo: an LSTM (recurrent.yml)
  n_envs: 16                    # x n_steps 256 = 4096 samples per update
  n_timesteps: 20000000         # run 2 (README "Training runs"): the curriculum reaches p = 1 at 10M
  vec_env: shared               # shared | subproc | dummy: shared-memory workers + a slice in the main process
                                # (README "Speed", benchmarks/train_speed.py); n_workers: default one per core
                                # beside the main process
  policy_kwargs:
    net_arch: {pi: [256, 256], vf: [256, 256]}
    activation_fn: elu
    log_std_init: -1.0
    use_roa: true               # false: actor on [obs, flattened history], no encoder (ablation)
    use_history: true           # false (with use_roa false): actor on the current observation only (ablation)
    latent_dim: 20
    encoder_arch: [64]
  ppo:
    learning_rate: 1.0e-4       # 3e-4 moved the policy too far per update in the pre-study (KL 0.1-0.17)
    n_steps: 256                # per env: 4096 samples per update
    batch_size: 1024
    n_epochs: 5
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    vf_coef: 0.5
    max_grad_norm: 1.0
    target_kl: 0.03
  roa:                          # Regularized Online Adaptation (Fu et al. 2022)
    enabled: true
    lambda_start: 0.0
    lambda_end: 0.1
    delay: 0.1                  # fraction of training before lambda starts to ramp
    ramp: 0.4                   # fraction of training over which lambda ramps to lambda_end
    adaptation_lr: 1.0e-3
    estimate_every: 20          # every 20th rollout acts with the adaptation module's estimate
  lcp:                          # Lipschitz-Constrained Policies gradient penalty (Chen et al. 2024)
    enabled: true
    coef: 0.002
    subsample: 1.0              # share of each minibatch the penalty is estimated on
    path: deployed              # deployed: history -> phi -> actor on every rollout, its gradient reaching phi
  recurrent:                    # algo recurrent_ppo's LSTM (sb3-contrib's arguments); unused by fall_ppo
    lstm_hidden_size: 256
    n_lstm_layers: 1
    enable_critic_lstm: true
  normalize:
    norm_obs: true
    norm_reward: true
    clip_obs: 10.0
    clip_reward: 10.0
  env:
    episode_seconds: 3.5        # fixed length, 175 policy steps
    action_scale: 1.0           # PD target = nominal pose + action_scale * a, a in [-1, 1]
    pd_gain_scale: 1.0          # x the fall-protection PD (walker gains x10)
    crouch: 1.2                 # nominal pose = default + a 1.2 crouch (knees +1.2 rad): a = 0 is a soft crouch,
    leg_gain_scale: 0.1         # with leg PD gains x0.1, which falls with less motion energy than DPC
    leg_gain_max: 0.0           # > 0: a 30th action, DPC's hold (legs x this) until s <= 0 (0: none; README)
    hold_window: 0              # > 0 (ticks): s may release the hold only that long, then release.yml's rule (README)
    walker_bank_seconds: 4.0
    ankle_contact_weight: 0.1   # the ankle links' weight in body_contact (standing feet carry m.g); 1 elsewhere
    wrist_contact_weight: 1.0   # the wrist links' (the hands a bracing fall lands on), as every other body
  reward_weights:               # Table I of the paper plus motion_energy; 0 switches a term off
    root_velocity: -1.03125
    critical_contact: -0.02
    body_contact: -0.001
    actuation_impulse: -7.25
    dof_pos_limits: -29.0
    torque_limits: -24.65
    torques: -0.0029
    action_rate: -0.0066667
    dof_acc: -0.0002
    motion_energy: -5.0         # not in the paper: the benchmark's motion energy as a penalty
  break_reward_weights: {}      # replace reward_weights' in actuator-failure episodes (a term left out keeps
                                # its weight); e.g. {contact_force_peak: 0.0} charges the peak in pushes only
  curriculum:                   # Table II ranges live in g1fall/curriculum.py; these shape the rest
    enabled: true
    progress_fraction: 0.5      # p reaches 1 halfway: the second half trains on the full ranges
    break_prob: 0.5             # actuator failures: half the episodes (walk-break contact force)
    push_duration: [0.05, 0.15]  # U(0.5, 1.5) x the benchmark push (half-sine, 0.1 s); the profile follows it
    push_force: [150.0, 850.0]  # N, the push magnitude range at p = 1 (Table II's; from (50, 350) at p = 0)
    event_time: [0.1, 0.4]
    walk_start_prob: 0.5
    late_takeover_prob: 0.0     # episodes taken over as deployed: the walker keeps control until the detector fires
    late_takeover_max: 1.0      # s; an event the walker rides out this long gives an ordinary episode
    late_takeover_holder: walker  # walker (until the detector fires) | dpc (DPC's stiff hold until release.yml fires)
    friction: [0.5, 1.0]
    torso_mass_offset: [-1.0, 2.0]
    gain_scale: [0.9, 1.1]
    latency_steps: [0, 2]
  train:
    checkpoint_every: 500000    # env steps
    eval_every: 250000          # env steps; damage metrics on the training selection subset (0: off)
    eval_rollouts: 4            # 16 off-grid configs x 4 rollouts, ~7 s per evaluation
    torch_threads: 1            # during collection (more threads only slow small batches)
    learner_threads: 0          # during the update, when the envs idle: 0 = one per core
    freeze_normalization: false  # true: VecNormalize statistics stay as loaded (fine-tunes)
    lr_anneal_start: 0          # with lr_final: X (unset: a constant rate), the learning rate falls linearly
                                # from ppo.learning_rate at this env step to X at the last step

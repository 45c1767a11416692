# The paper's recipe as first run here (run 1, README "Training experiments"): Table I weights only, the
# default pose as the action's centre, the stiff fall-protection PD. `g1fall train --hyperparams hyperparams/paper.yml`.
# g1fall training hyperparameters, keyed by env id (rl-zoo3 style). Every key is validated on load.
G1Fall-v0:
  n_envs: 4
  n_timesteps: 3000000          # ~50 min on 2 cores (~1,000 steps/s)
  vec_env: shared               # shared | subproc | dummy (README "Speed"); 4 envs x 1024 steps as run 1 had
  policy_kwargs:
    net_arch: {pi: [256, 256], vf: [256, 256]}
    activation_fn: elu
    log_std_init: -1.0
    use_roa: true               # false: actor on [obs, flattened history], no encoder (ablation)
    latent_dim: 20
    encoder_arch: [64]
  ppo:
    learning_rate: 1.0e-4       # 3e-4 moved the policy too far per update in the pre-study (KL 0.1-0.17)
    n_steps: 1024               # per env: 4096 samples per update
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
  normalize:
    norm_obs: true
    norm_reward: true
    clip_obs: 10.0
    clip_reward: 10.0
  env:
    episode_seconds: 3.5        # fixed length, 175 policy steps
    action_scale: 1.0           # PD target = default pose + action_scale * a, a in [-1, 1]
    walker_bank_seconds: 4.0
    ankle_contact_weight: 0.1   # the ankle links' weight in body_contact (standing feet carry m.g); 1 elsewhere
  reward_weights:               # Table I of the paper; 0 switches a term off
    root_velocity: -1.03125
    critical_contact: -0.02
    body_contact: -0.001
    actuation_impulse: -7.25
    dof_pos_limits: -29.0
    torque_limits: -24.65
    torques: -0.0029
    action_rate: -0.006666666666666666  # -(2/3)·10⁻², Table I
    dof_acc: -0.0002
  break_reward_weights: {}      # replace reward_weights' in actuator-failure episodes (a term left out keeps
                                # its weight); e.g. {contact_force_peak: 0.0} charges the peak in pushes only
  curriculum:                   # Table II ranges live in g1fall/curriculum.py; these shape the rest
    enabled: true
    progress_fraction: 0.8
    break_prob: 0.2
    push_duration: [0.05, 0.15]  # U(0.5, 1.5) x the benchmark push (half-sine, 0.1 s); the profile follows it
    push_force: [150.0, 850.0]  # N, the push magnitude range at p = 1 (Table II's; from (50, 350) at p = 0)
    event_time: [0.1, 0.4]
    walk_start_prob: 0.3
    friction: [0.5, 1.0]
    torso_mass_offset: [-1.0, 2.0]
    gain_scale: [0.9, 1.1]
    latency_steps: [0, 2]
  train:
    checkpoint_every: 200000    # env steps
    eval_every: 250000          # env steps; damage metrics on a fixed benchmark subset (0: off)
    eval_rollouts: 1
    torch_threads: 1            # during collection
    learner_threads: 0          # during the update: one per core
    freeze_normalization: false  # true: VecNormalize statistics stay as loaded (fine-tunes)

# g1fall training hyperparameters, keyed by env id (rl-zoo3 style). Every key is validated on load; a key left
# out takes its default (g1fall/learn/config.py: the paper's recipe, hyperparams/paper.yml). This file sets them all.
# Run 38: run 37's recipe (every episode an actuator failure from a walk, 30 % tried as the gate's late takeovers)
# started from the shipped fault network itself, run 34's best model (16,250,000 steps), for 1.5M steps with the rate
# annealed from 1e-4 to 0 (run 37, from run 2's 14.1M, bought walk-break contact force and lost energy until its rate
# had annealed: results/training/run37/decision.md). Judged as the split file's fault network
# (results/training/run38/selection_rule.md).
G1Fall-v0:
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
    walker_bank_seconds: 4.0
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
    motion_energy: -10.0        # not in the paper: the benchmark's motion energy as a penalty (ppo.yml: -5)
  curriculum:                   # Table II ranges live in g1fall/curriculum.py; these shape the rest
    enabled: true
    progress_fraction: 0.5      # p reaches 1 halfway: the second half trains on the full ranges
    break_prob: 1.0             # every episode an actuator failure (run 37; run 34: 0.5): the fault network meets nothing else
    push_duration: [0.05, 0.15]  # U(0.5, 1.5) x the benchmark push (half-sine, 0.1 s); the profile follows it
    event_time: [0.1, 0.4]
    walk_start_prob: 1.0        # every episode from a walk (run 37; run 34: 0.5): the benchmark fails actuators while walking only
    late_takeover_prob: 0.3     # episodes tried as the fault gate's late takeovers (run 34's change; run 9: 0)
    late_takeover_max: 2.0      # s; a failure the hold rides out this long gives an ordinary episode
    late_takeover_holder: gate  # hyperparams/hold_gate.yml's hold and release rule (the shipped gate)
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
    lr_final: 0.0               # the learning rate falls linearly from ppo.learning_rate ...
    lr_anneal_start: 16250000   # ... at this step (run 34's best model, the start) to lr_final at the last step

# g1fall tune: the search space. Reward weights are sampled log-uniformly in [low, high] (one sign:
# the paper's, negative); terms not listed keep the weight of the base hyperparams file.
reward_weights:
  root_velocity: [-10.3125, -0.103125]   # paper -1.03125
  critical_contact: [-0.2, -0.002]   # paper -0.02
  body_contact: [-0.01, -0.0001]   # paper -0.001
  actuation_impulse: [-72.5, -0.725]   # paper -7.25
  dof_pos_limits: [-290, -2.9]   # paper -29
  torque_limits: [-246.5, -2.465]   # paper -24.65
  torques: [-0.029, -0.00029]   # paper -0.0029
  action_rate: [-0.0666667, -0.000666667]   # paper -0.00666667
  dof_acc: [-0.002, -2.0e-05]   # paper -0.0002
  motion_energy: [-50.0, -0.5]   # ours, not in the paper (ppo.yml: -5; paper.yml: off)
ppo:                     # only with --tune-ppo
  learning_rate: [3.0e-5, 3.0e-4]
  ent_coef: [0.0, 0.01]
  clip_range: [0.1, 0.3]
timesteps_per_trial: 500000   # ~4-6.5 min a trial at the measured 1,300-2,000 steps/s: 50 trials in ~4-6 h on 2 cores
n_envs: 16                    # x ppo.yml's n_steps 256: the 4096 samples per update of the base recipe
eval_rollouts: 2              # rollouts per config of the tuning subset
report_every: 100000          # intermediate evaluation (the trial's curve) every this many steps
prune_at: 0                   # no pruning: no evaluation before 400k ranked the final scores (README, Tuning)
seed: 777                     # the tuning subset's seed, distinct from evaluation and training seeds
confirm_top: 5                # a finished study rescores its 5 best complete trials ...
confirm_seeds: [778, 779, 780]  # ... at these subset seeds; best.yml is the best mean over 777-780

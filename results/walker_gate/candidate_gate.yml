# The fault hold gate of the shipped policy (g1fall export --hold-gate; HoldGate in g1fall/contract.py): an actuator
# fault at a commanded walking speed at or below max_speed is met with DPC's stiff hold until the release rule below
# fires on the pelvis IMU, then the network takes over; every other event goes to the network at once.
# DPC's hold stood after failures at 0.1, 0.15 and 0.2 m/s (28, 18 and 5 of 48 rollouts), never at 0.25 or 0.3 m/s
# (0 of 96) nor after a push of the benchmark's forces (results/hold_gate/README.md).
max_speed: 0.2   # m/s
# The rule that ends the gate's hold: the fall detector's keys (g1fall/bench/detector.py). Faster than
# hyperparams/release.yml (--trigger hold): a slow walker's failure topples slowly, and a late takeover lands hard.
# Chosen among five rules behind the gate at seeds 11, 12 and confirmed at 13, 14 (results/hold_gate/rule_study.md):
# it drops no robot that DPC's hold keeps up for 10 s in 672 rollouts at 0.15 m/s, where the faster rule shipped
# before it (tilt_min 0.075) dropped 8.
release:
  tilt_max: 0.3        # rad
  tilt_min: 0.1        # rad
  tilt_rate_min: 0.3   # rad/s
  consecutive: 1       # ticks
# Candidate (results/walker_gate/selection_rule.md): the four ankle actuators leave the walker in control.
walker_faults: [left_ankle_pitch, left_ankle_roll, right_ankle_pitch, right_ankle_roll]

# The fault gate of the shipped policy (g1fall export --hold-gate; FaultGate in g1fall/contract.py). At an actuator
# fault of one of walker_faults the walker keeps control and the network takes over when the deployed fall detector
# fires (hyperparams/detector.yml, as with --trigger detector); any other fault at a commanded walking speed at or
# below max_speed is met with DPC's stiff hold until the release rule below fires on the pelvis IMU, then the network
# takes over; every other event (every push) goes to the network at once.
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
# The walker walked on after every failure of these four, at every speed from 0.1 to 0.75 m/s (0 falls in 128
# rollouts over 6 s at seed 3, 0 in 48 over 20 s at seed 4), where the network taking over at the failure falls in
# nearly all; it fell after some hip-roll failures and after every knee, hip-pitch and hip-yaw failure
# (results/walker_gate/README.md, chosen by the rule in results/walker_gate/selection_rule.md).
walker_faults: [left_ankle_pitch, left_ankle_roll, right_ankle_pitch, right_ankle_roll]

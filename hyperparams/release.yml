# The stiff hold's release rule (g1fall evaluate --trigger hold): DPC holds from the event until this fires, then
# the fall controller takes over. The fall detector's keys (g1fall/bench/detector.py), with lower thresholds than
# hyperparams/detector.yml: a robot under DPC's stiff hold tilts less than the walker does under a push it rides
# out. Chosen with benchmarks/probes/release_probe.py on walk-break, seeds 3 and 4 (README, "Hold gate").
tilt_max: 0.3          # rad: tilted this far is a fall, whatever the rate
tilt_min: 0.1          # rad: from here on, tilting away faster than tilt_rate_min is a fall
tilt_rate_min: 0.5     # rad/s
gyro_min: 0.0          # rad/s (0 = off)
consecutive: 2         # ticks in a row

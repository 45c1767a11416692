# g1fall fall detector (g1fall/detector.py): pelvis IMU only, 50 Hz. Measured figures: README, "Deployment".
tilt_max: 0.6          # rad: tilted this far is a fall, whatever the rate
tilt_min: 0.25         # rad: from here on, tilting away fast is a fall
tilt_rate_min: 1.0     # rad/s
gyro_min: 0.0          # rad/s: extra condition on |omega| for the fast rule (0 = off)
consecutive: 2         # ticks in a row

tilt_max: 0.3
tilt_min: 0.1
tilt_rate_min: 0.3
gyro_min: 0.0
consecutive: 1

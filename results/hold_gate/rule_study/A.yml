max_speed: 0.2
release:
  tilt_max: 0.3
  tilt_min: 0.1
  tilt_rate_min: 0.5
  consecutive: 2

# written by frame simulate
name: vlp16
beams: 16
vfov_min_deg: -15
vfov_max_deg: 15
max_range_m: 100
horizontal_resolution_deg: 0.2
range_noise_m: 0.02

{beams: 64, vfov_min_deg: -24.9, vfov_max_deg: 2.0, max_range_m: 120}

# A CPU-sized rig for demos and tests: a 128 x 128 camera over a 23 mm field
# (0.18 mm per pixel) and a 160 x 200 projector of the same pitch, so the
# projector field again overfills the camera's. Fringe counts 32/8/1 keep the
# finest camera period above 3 px with TPU ratios of 4 and 8.
projector:
  width: 160
  height: 200
  pitch_mm: 0.18
camera:
  width: 128
  height: 128
  pitch_mm: 0.18
fringes:
  axis: rows
  fringe_counts: [32, 8, 1]
  carrier_periods_px: [4, 6, 10]
  psp_steps: [9, 6, 6]
  a: 0.5
  b: 0.5
optics:
  mtf_cycles_per_mm: 0
  max_phase_gradient: 0
geometry:
  working_distance_mm: 300
  projector_distance_mm: 300
  triangulation_angle_deg: 20
radiometry:
  supersample: 2
  projector_gamma: 1.0
  projector_defocus_px: 0.5
  camera_defocus_px: 0.4
  background: 0.02
  ambient: 0.03
  exposure: 0.8
  full_well_e: 8000
  read_noise_dn: 0.6

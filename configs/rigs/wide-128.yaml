# The CPU-sized rig of the end-to-end example (docs/your-rig.md): a 128 x 128
# camera over a 102 mm field from 150 mm (a 37-degree field of view, wide
# enough for hsure-calib) and a 160 x 200 projector of the same pitch, with
# the fringe set of configs/rigs/cpu-128.yaml.
projector:
  width: 160
  height: 200
  pitch_mm: 0.8
camera:
  width: 128
  height: 128
  pitch_mm: 0.8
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
  working_distance_mm: 150
  projector_distance_mm: 150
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

# The article's rig: DLP LightCrafter 4500 (912 x 1140) and a camera whose
# 5472 x 3648 frames are centre-cropped to 3648 x 3648 and area-downsampled to
# 912 x 912 (about 25 um per pixel on the object). The projector field is
# larger than the camera's, so the lowest frequency's 0 = 2 pi line (the
# projector's first row) stays outside the view (docs/method.md section 5).
projector:
  width: 912
  height: 1140
  pitch_mm: 0.025        # projector pixel footprint on the reference plane
camera:
  width: 912
  height: 912
  pitch_mm: 0.025        # after the crop and 4x INTER_AREA downsampling
fringes:
  axis: rows             # the phase encodes the projector row (the article's y^p)
  fringe_counts: [64, 8, 1]          # periods over the 1140 rows: high, mid, low
  carrier_periods_px: [4, 6, 9]      # projector px along x: f_car,1 > f_car,2 > f_car,3
  psp_steps: [9, 6, 6]
  a: 0.5
  b: 0.5
optics:
  mtf_cycles_per_mm: 0     # unknown for the article's lens: term left out of p_min
  max_phase_gradient: 0    # the article's |grad phi|_max; 0 leaves its term out
geometry:
  working_distance_mm: 300
  projector_distance_mm: 300
  triangulation_angle_deg: 20
radiometry:
  supersample: 4             # the article: 3648 x 3648 crop area-downsampled to 912 x 912
  projector_gamma: 1.0       # a gamma-compensated projector
  projector_defocus_px: 0.7
  camera_defocus_px: 0.4
  background: 0.02
  ambient: 0.03
  exposure: 0.8
  full_well_e: 8000
  read_noise_dn: 0.6

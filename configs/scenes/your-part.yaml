# Scenes of one user part for the end-to-end example (docs/your-rig.md): the
# L-bracket of configs/parts/l-bracket.stl (30 x 20 x 16 mm), one or two per
# scene on the measuring table, turned at random and tilted by up to 10
# degrees, with the demo scenes' albedo, texture and lighting variation.
count: 40
seed: 1
objects_per_scene: [1, 2]
shape_weights: {freeform: 0, sphere: 0, cylinder: 0, box_steps: 0}
meshes:
  - {file: ../parts/l-bracket.stl, scale: 1.0, weight: 1, max_tilt_deg: 10}
max_plane_tilt_deg: 3
albedo: [0.35, 0.95]
max_albedo_patches: 2
max_texture_amplitude: 0.1
ambient_scale: [0.5, 2.0]
exposure_scale: [0.75, 1.1]
valid_height_mm: [-3, 25]
amplitude_threshold: 0.03

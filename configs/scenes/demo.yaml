# Random scenes for the CPU demo: sculpted free-form surfaces, spheres,
# cylinders and stepped boxes on a slightly tilted reference plane, with
# albedo patches and texture. Sizes are fractions of the camera field.
count: 100
seed: 1
objects_per_scene: [1, 4]
shape_weights: {freeform: 4, sphere: 1, cylinder: 1, box_steps: 1}
object_size: [0.15, 0.45]
object_height_mm: [1, 6]
max_plane_tilt_deg: 6
albedo: [0.35, 0.95]
max_albedo_patches: 3
max_texture_amplitude: 0.15
ambient_scale: [0.5, 2.0]
exposure_scale: [0.75, 1.1]
valid_height_mm: [-3, 15]
amplitude_threshold: 0.03
sequence:
  rotation_deg_per_frame: 4
  translation_mm_per_frame: 0.3

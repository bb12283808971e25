# A ChArUco board for configs/rigs/calib-256.yaml: 6 x 4 inner corners of
# 9 mm squares (7 x 5 squares, 22 camera pixels), 4x4 ArUco markers of 0.75
# of a square (about 2.8 camera pixels per marker cell) in the light squares,
# a light border half a square wide: 72 x 54 mm in all.
pattern: charuco
cols: 6
rows: 4
spacing_mm: 9
dictionary: 4x4_50
marker_ratio: 0.75
margin_mm: 4.5
dark_albedo: 0.15
light_albedo: 0.85

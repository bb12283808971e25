# A chessboard for configs/rigs/calib-256.yaml: 7 x 5 inner corners of 6 mm
# squares (15 camera pixels) with a light border one square wide, 60 x 48 mm
# in all, so that it stays whole in the 102 mm field when tilted.
pattern: chessboard
cols: 7
rows: 5
spacing_mm: 6
margin_mm: 6
dark_albedo: 0.15
light_albedo: 0.85

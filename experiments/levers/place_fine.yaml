# Lever row 14 of docs/ablations.md (Levers for the CPU recipe).
# Eq. 4 on finer cells: pooled heightmaps of 4 x 4-pixel cells (1.4 cm at 128 px) instead of the
# trunks' 8 x 8, with a 5-cell template (7 cm), so that PLACEs land closer to their goals.
# Stated over experiments/cpu.yaml: every key it changes, each marked with the lever row that
# introduced it; its own change is marked "this lever".
base: ../cpu.yaml
name: lever_place_fine
env:
  num_objects_max: 7                # row 12 (levers/objects_3to7.yaml)
  rewards:
    push_harmful: 0.0               # row 2 (levers/push_harmful.yaml)
    push_idle: 0.0                  # row 7 (levers/push_idle.yaml)
model:
  eq3:
    similarity: pixels              # row 8 (levers/push_idle_eq3_pixels.yaml)
  eq4:
    crop_cells: 5                   # this lever (row 14)
    outside_forbidden: true         # row 10 (levers/place_outside.yaml)
    pixel_stride: 4                 # this lever (row 14)
policy:
  skips:
    tried_radius: 0.02              # row 9 (levers/skip_tried.yaml)

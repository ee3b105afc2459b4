# Lever row 16' of docs/ablations.md (Levers for the CPU recipe).
# The env marks, on put_back_mask, the footprint of an object that a PLACE put back within 3 cm of
# where it was grasped while the 10 x 10 cm around it stayed unchanged (env.tried_put_backs); the
# actor that skips tried actions skips every GRASP on it. Not in the recipe.
# Stated over experiments/cpu.yaml: every key it changes, each marked with the lever row that
# introduced it; its own change is marked "this lever".
base: ../cpu.yaml
name: lever_put_backs
env:
  num_objects_max: 7                # row 12 (levers/objects_3to7.yaml)
  rewards:
    push_harmful: 0.0               # row 2 (levers/push_harmful.yaml)
    push_idle: 0.0                  # row 7 (levers/push_idle.yaml)
  tried_put_backs: true             # this lever (row 16')
model:
  eq3:
    similarity: pixels              # row 8 (levers/push_idle_eq3_pixels.yaml)
  eq4:
    crop_cells: 5                   # row 14 (levers/place_fine.yaml)
    outside_forbidden: true         # row 10 (levers/place_outside.yaml)
    pixel_stride: 4                 # row 14 (levers/place_fine.yaml)
    template: lifted                # row 15 (levers/place_lifted.yaml)
policy:
  skips:
    tried_radius: 0.02              # row 9 (levers/skip_tried.yaml)

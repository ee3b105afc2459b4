# Lever row 17 of docs/ablations.md (Levers for the CPU recipe).
# Eq. 4's occupancy term weighted 3 instead of the paper's 1 (model.eq4.occupancy_weight), so that
# overlap outweighs a look-alike's template match. No weight depends on it. Not in the recipe.
# Stated over experiments/cpu.yaml: every key it changes, each marked with the lever row that
# introduced it; its own change is marked "this lever".
base: ../cpu.yaml
name: lever_place_occupancy
env:
  num_objects_max: 7                # row 12 (levers/objects_3to7.yaml)
  rewards:
    push_harmful: 0.0               # row 2 (levers/push_harmful.yaml)
    push_idle: 0.0                  # row 7 (levers/push_idle.yaml)
  tried_put_backs: true             # row 16' (levers/put_backs.yaml)
model:
  eq3:
    similarity: pixels              # row 8 (levers/push_idle_eq3_pixels.yaml)
  eq4:
    crop_cells: 5                   # row 14 (levers/place_fine.yaml)
    occupancy_weight: 3.0           # this lever (row 17)
    outside_forbidden: true         # row 10 (levers/place_outside.yaml)
    pixel_stride: 4                 # row 14 (levers/place_fine.yaml)
    template: lifted                # row 15 (levers/place_lifted.yaml)
policy:
  skips:
    tried_radius: 0.02              # row 9 (levers/skip_tried.yaml)

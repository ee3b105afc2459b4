# Lever row 15 of docs/ablations.md (Levers for the CPU recipe).
# Eq. 4's template and footprint keep only the pixels the GRASP lifted (model.eq4.template:
# lifted: where the pre-grasp depth stands above the depth after the grasp), not the neighbours
# inside the crop window.
# Stated over experiments/cpu.yaml: every key it changes, each marked with the lever row that
# introduced it; its own change is marked "this lever".
base: ../cpu.yaml
name: lever_place_lifted
env:
  num_objects_max: 7                # row 12 (levers/objects_3to7.yaml)
  rewards:
    push_harmful: 0.0               # row 2 (levers/push_harmful.yaml)
    push_idle: 0.0                  # row 7 (levers/push_idle.yaml)
model:
  eq3:
    similarity: pixels              # row 8 (levers/push_idle_eq3_pixels.yaml)
  eq4:
    crop_cells: 5                   # row 14 (levers/place_fine.yaml)
    outside_forbidden: true         # row 10 (levers/place_outside.yaml)
    pixel_stride: 4                 # row 14 (levers/place_fine.yaml)
    template: lifted                # this lever (row 15)
policy:
  skips:
    tried_radius: 0.02              # row 9 (levers/skip_tried.yaml)

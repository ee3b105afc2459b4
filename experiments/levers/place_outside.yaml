# Lever row 10 of docs/ablations.md (Levers for the CPU recipe).
# Eq. 4's occupancy term counts the cells beyond the heightmap as forbidden
# (model.eq4.outside_forbidden), so that a PLACE hanging over the workspace's edge looks as occupied
# as it is.
# Stated over experiments/cpu.yaml: every key it changes, each marked with the lever row that
# introduced it; its own change is marked "this lever".
base: ../cpu.yaml
name: lever_place_outside
env:
  num_objects_max: 5                # row 4 (levers/objects_3to5.yaml)
  rewards:
    push_harmful: 0.0               # row 2 (levers/push_harmful.yaml)
    push_idle: 0.0                  # row 7 (levers/push_idle.yaml)
model:
  eq3:
    similarity: pixels              # row 8 (levers/push_idle_eq3_pixels.yaml)
  eq4:
    outside_forbidden: true         # this lever (row 10)
policy:
  skips:
    tried_radius: 0.02              # row 9 (levers/skip_tried.yaml)

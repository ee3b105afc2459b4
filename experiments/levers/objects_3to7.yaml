# Lever row 12 of docs/ablations.md (Levers for the CPU recipe).
# 3-7-object general training scenes (env.num_objects_max: 7): the failures concentrate at 6-7
# objects, counts that 3-5-object training never shows.
# Stated over experiments/cpu.yaml: every key it changes, each marked with the lever row that
# introduced it; its own change is marked "this lever".
base: ../cpu.yaml
name: lever_objects_3to7
env:
  num_objects_max: 7                # this lever (row 12)
  rewards:
    push_harmful: 0.0               # row 2 (levers/push_harmful.yaml)
    push_idle: 0.0                  # row 7 (levers/push_idle.yaml)
model:
  eq3:
    similarity: pixels              # row 8 (levers/push_idle_eq3_pixels.yaml)
  eq4:
    outside_forbidden: true         # row 10 (levers/place_outside.yaml)
policy:
  skips:
    tried_radius: 0.02              # row 9 (levers/skip_tried.yaml)

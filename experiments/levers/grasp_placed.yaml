# Lever row 11 of docs/ablations.md (Levers for the CPU recipe).
# A negative GRASP reward for lifting an object that already lies within the completion threshold
# of its goal (env.rewards.grasp_placed: -0.5; cpu.yaml pays 0.0, the paper 1.0), so that lifting a
# placed object ranks below trying elsewhere. Not in the recipe.
# Stated over experiments/cpu.yaml: every key it changes, each marked with the lever row that
# introduced it; its own change is marked "this lever".
base: ../cpu.yaml
name: lever_grasp_placed
env:
  num_objects_max: 5                # row 4 (levers/objects_3to5.yaml)
  rewards:
    grasp_placed: -0.5              # this lever (row 11)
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

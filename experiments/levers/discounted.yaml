# Lever row 13 of docs/ablations.md (Levers for the CPU recipe).
# Discounted targets (loss.gamma: 0.5, VPG's, with TorchRL's soft-updated target network), so that
# a GRASP or PUSH that clears a covered goal sees the value of what follows. Not in the recipe.
# Stated over experiments/cpu.yaml: every key it changes, each marked with the lever row that
# introduced it; its own change is marked "this lever".
base: ../cpu.yaml
name: lever_discounted
env:
  num_objects_max: 5                # row 4 (levers/objects_3to5.yaml)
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
loss:
  gamma: 0.5                        # this lever (row 13)

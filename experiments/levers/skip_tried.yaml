# Lever row 9 of docs/ablations.md (Levers for the CPU recipe).
# The actor skips tried actions (policy.skips.tried_radius): no action within 2 cm, same primitive
# and rotation, of one already taken from a scene that looks like the current one, in training and
# in evaluation: a deterministic simulation and a greedy policy otherwise repeat what changed nothing.
# Stated over experiments/cpu.yaml: every key it changes, each marked with the lever row that
# introduced it; its own change is marked "this lever".
base: ../cpu.yaml
name: lever_skip_tried
env:
  num_objects_max: 5                # row 4 (levers/objects_3to5.yaml)
  rewards:
    push_harmful: 0.0               # row 2 (levers/push_harmful.yaml)
    push_idle: 0.0                  # row 7 (levers/push_idle.yaml)
model:
  eq3:
    similarity: pixels              # row 8 (levers/push_idle_eq3_pixels.yaml)
policy:
  skips:
    tried_radius: 0.02              # this lever (row 9)

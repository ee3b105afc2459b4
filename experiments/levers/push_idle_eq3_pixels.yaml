# Lever row 8 of docs/ablations.md (Levers for the CPU recipe).
# Row 7 with Eq. 3's similarity on the pooled heightmaps (row 5's change): with pushes paid only
# when they singulate, PUSH no longer wins the argmaxes that GRASP gives up on placed objects.
# Stated over experiments/cpu.yaml: every key it changes, each marked with the lever row that
# introduced it; its own change is marked "this lever".
base: ../cpu.yaml
name: lever_push_idle_eq3_pixels
env:
  num_objects_max: 5                # row 4 (levers/objects_3to5.yaml)
  rewards:
    push_harmful: 0.0               # row 2 (levers/push_harmful.yaml)
    push_idle: 0.0                  # row 7 (levers/push_idle.yaml)
model:
  eq3:
    similarity: pixels              # this lever (row 8)

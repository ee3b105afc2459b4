# Lever row 6 of docs/ablations.md (Levers for the CPU recipe).
# Rows 3, 4 and 5 together: 3-5-object training scenes, a goal-aware PUSH head and Eq. 3's
# similarity on the pooled heightmaps.
# Stated over experiments/cpu.yaml: every key it changes, each marked with the lever row that
# introduced it; its own change is marked "this lever".
base: ../cpu.yaml
name: lever_goal_aware
env:
  num_objects_max: 5                # row 4 (levers/objects_3to5.yaml)
  rewards:
    push_harmful: 0.0               # row 2 (levers/push_harmful.yaml)
model:
  eq3:
    similarity: pixels              # this lever (row 6)
    push: true                      # this lever (row 6)

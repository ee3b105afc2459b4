# Lever row 4 of docs/ablations.md (Levers for the CPU recipe).
# Train on general scenes of 3, 4 and 5 objects (by scenario seed) instead of 3 only (the paper
# trains on 5), with the same iteration budget.
# Stated over experiments/cpu.yaml: every key it changes, each marked with the lever row that
# introduced it; its own change is marked "this lever".
base: ../cpu.yaml
name: lever_objects_3to5
env:
  num_objects_max: 5                # this lever (row 4)
  rewards:
    push_harmful: 0.0               # row 2 (levers/push_harmful.yaml)

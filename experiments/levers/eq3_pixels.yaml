# Lever row 5 of docs/ablations.md (Levers for the CPU recipe).
# Eq. 3's similarity compares the pooled heightmaps instead of the randomly initialised trunks'
# features (model.eq3.similarity: pixels), so that GRASP tells a placed object from a
# misplaced one.
# Stated over experiments/cpu.yaml: every key it changes, each marked with the lever row that
# introduced it; its own change is marked "this lever".
base: ../cpu.yaml
name: lever_eq3_pixels
env:
  rewards:
    push_harmful: 0.0               # row 2 (levers/push_harmful.yaml)
model:
  eq3:
    similarity: pixels              # this lever (row 5)

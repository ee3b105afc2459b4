# Lever row 3 of docs/ablations.md (Levers for the CPU recipe).
# A goal-aware PUSH head (model.eq3.push: Eq. 3's subtraction before the PUSH head too):
# without the goal in its input, PUSH cannot tell a placed object from a misplaced one.
# Stated over experiments/cpu.yaml: every key it changes, each marked with the lever row that
# introduced it; its own change is marked "this lever".
base: ../cpu.yaml
name: lever_push_correlation
env:
  rewards:
    push_harmful: 0.0               # row 2 (levers/push_harmful.yaml)
model:
  eq3:
    push: true                      # this lever (row 3)

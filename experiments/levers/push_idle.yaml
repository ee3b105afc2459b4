# Lever row 7 of docs/ablations.md (Levers for the CPU recipe).
# Pay a PUSH only when it singulates (env.rewards.push_idle: 0.0): some object it moved had a
# neighbour within env.rewards.clutter_radius and ended farther from its nearest neighbour (the paper
# pushes "only to singulate cluttered objects").
# Stated over experiments/cpu.yaml: every key it changes, each marked with the lever row that
# introduced it; its own change is marked "this lever".
base: ../cpu.yaml
name: lever_push_idle
env:
  num_objects_max: 5                # row 4 (levers/objects_3to5.yaml)
  rewards:
    push_harmful: 0.0               # row 2 (levers/push_harmful.yaml)
    push_idle: 0.0                  # this lever (row 7)

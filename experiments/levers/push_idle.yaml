# Lever (docs/ablations.md): pay a PUSH only when it singulates (env.rewards.push_idle: 0.0): some
# object that it moved had a neighbour within env.rewards.clutter_radius (8 cm, centre to centre)
# and ended farther from its nearest neighbour. On top of objects_3to5.yaml (row 4), whose failures
# still include pushes that bring no object closer to its goal (push_no_progress): the paper pushes
# "only to singulate cluttered objects", and its reward pays for any depth change.
base: objects_3to5.yaml
name: lever_push_idle
env:
  rewards:
    push_idle: 0.0

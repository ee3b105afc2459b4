# Lever (docs/ablations.md): push_idle_eq3_pixels.yaml + the actor skips tried actions
# (policy.skip_tried_radius: 0.02 m). The failure causes of row 8's recipe showed that most failed
# episodes end by repeating one action for the rest of the episode (the same PUSH 20-30 times in a
# row): the simulation is deterministic, so a greedy policy whose Q maps do not change with the scene
# repeats what changed nothing. The env lists the actions already taken from a scene that looks like
# the current one (tried_actions); the actor masks their repeats within 2 cm, in training and in
# evaluation.
base: push_idle_eq3_pixels.yaml
name: lever_skip_tried
policy:
  skip_tried_radius: 0.02

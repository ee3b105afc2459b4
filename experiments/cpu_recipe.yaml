# The CPU recipe: the strongest lever rows of docs/ablations.md together, trained longer.
# - env.rewards.push_harmful: 0.0 (levers/push_harmful.yaml, row 2): no reward for a PUSH that knocks
#   a placed object off its goal or pushes an object out of the workspace;
# - 3-5-object general training scenes (levers/objects_3to5.yaml, row 4; the paper trains on 5);
# - env.rewards.push_idle: 0.0 (levers/push_idle.yaml, row 7): a PUSH is paid only when it singulates
#   (the paper pushes "only to singulate cluttered objects");
# - model.grasp_similarity_features: pixels (levers/push_idle_eq3_pixels.yaml, row 8): Eq. 3's
#   similarity compares the pooled heightmaps, so that the GRASP head leaves placed objects alone;
# - policy.skip_tried_radius: 0.02 (levers/skip_tried.yaml, row 9): the actor does not repeat, within
#   2 cm, an action already taken from a scene that looks like the current one (docs/api.md,
#   tried_actions), in training and in evaluation: the failed episodes of the recipe without it mostly
#   ended repeating one action until the step limit;
# - model.place_outside_forbidden: true (levers/place_outside.yaml, row 10): Eq. 4's occupancy term
#   counts the cells beyond the heightmap as forbidden, so that PLACE does not hang objects over the
#   workspace's edge;
# - 3500 iterations instead of 1500: within the hour of this 2-core CPU (docs/reproduction.md gives
#   the measured time).
# Everything else is experiments/cpu.yaml (its header says what that reduces from the paper, and why).
base: levers/place_outside.yaml
name: cpu_recipe
iterations: 3500

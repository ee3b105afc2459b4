# The CPU recipe: the strongest lever rows of docs/ablations.md together, trained longer.
# (It was levers/place_outside.yaml at 3500 iterations until the two seeds of levers 12 and 14 were
# measured on a fresh seed base, then levers/place_fine.yaml until lever 15, then levers/place_lifted.yaml
# until levers 20 and 21: docs/reproduction.md.)
# - env.rewards.push_harmful: 0.0 (levers/push_harmful.yaml, row 2): no reward for a PUSH that knocks
#   a placed object off its goal or pushes an object out of the workspace;
# - 3-5-object general training scenes (levers/objects_3to5.yaml, row 4; the paper trains on 5),
#   widened to 3-7 below;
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
# - 3-7-object general training scenes (levers/objects_3to7.yaml, row 12; replaces row 4's 3-5);
# - model.place_pixel_stride: 4 and model.place_crop_cells: 5 (levers/place_fine.yaml, row 14): Eq. 4
#   matches a 7 cm template in pooled heightmaps of 4 x 4-pixel cells (1.4 cm) instead of the trunks'
#   8 x 8, so that PLACEs land closer to their goals;
# - model.place_template: lifted (levers/place_lifted.yaml, row 15): Eq. 4's template and footprint keep
#   only the pixels that the GRASP lifted, not the neighbours inside the crop window;
# - model.place_colour_levels: 6 (levers/place_colours.yaml, row 20): Eq. 4 sees colour as kernel
#   responses to 216 prototype colours, so that objects of close colours no longer match as one;
# - model.place_template: outlined (levers/place_outlined.yaml, row 21): Eq. 4's lifted template with
#   a ring of bare table around the object, so that a larger object of the same colour does not
#   match the held one in full;
# - 3500 iterations instead of 1500: within the hour of this 2-core CPU (docs/reproduction.md gives
#   the measured time).
# Everything else is experiments/cpu.yaml (its header says what that reduces from the paper, and why).
base: levers/place_outlined.yaml
name: cpu_recipe
iterations: 3500

# Lever row 19 of docs/ablations.md (Levers for the CPU recipe).
# The actor skips every GRASP on a pixel where the scene already matches the goal: Eq. 3's
# similarity of the pooled heightmaps at or above policy.skips.goal_match_threshold, in cells of
# policy.skips.goal_match_stride pixels with a window of policy.skips.goal_match_window cells
# (rearrange.modules.GoalMatch). No weight depends on it. Not in the recipe.
# Stated over the frozen copy of the CPU recipe it was measured on (recipe_v6.yaml): its own
# change, marked "this lever".
base: recipe_v6.yaml
name: lever_goal_match
policy:
  skips:
    goal_match_stride: 4            # this lever (row 19)
    goal_match_threshold: 0.9       # this lever (row 19)
    goal_match_window: 3            # this lever (row 19)

# Lever (docs/ablations.md, row 19): cpu_recipe.yaml + the actor skips every GRASP on a pixel where
# the scene already matches the goal: Eq. 3's similarity of the pooled heightmaps (current vs goal)
# at or above policy.goal_match_threshold, in cells of policy.goal_match_stride pixels with a window
# of policy.goal_match_window cells (rearrange.modules.GoalMatch).
# The recipe's first failure cause is regrasp_placed: Eq. 3 only weakens the GRASP head's features
# where the goal matches, and the head still ranks some GRASPs of placed objects first. No weight
# depends on the rule, so it was measured on the recipe's trained checkpoint
# (rearrange eval --decision policy.goal_match_threshold=T --decision policy.goal_match_stride=S
# --decision policy.goal_match_window=W). The best of
# six settings on the tuning seeds (below: T = 0.9 in 4-pixel cells, window 3) removed put-backs but
# completed as many episodes as the recipe on fresh seeds (104 of 120 both): not adopted.
base: ../cpu_recipe.yaml
name: lever_goal_match
policy:
  goal_match_threshold: 0.9
  goal_match_stride: 4
  goal_match_window: 3

# Lever (docs/ablations.md): rows 3, 4 and 5 together: 3-5-object training scenes, a goal-aware PUSH
# head (model.push_correlation) and Eq. 3's similarity on the pooled heightmaps
# (model.grasp_similarity_features: pixels). Row 5 alone cut the re-grasps of placed objects but let
# PUSH, blind to the goal, win more argmaxes and knock placed objects off; the goal-aware PUSH head
# is meant to stop that.
base: objects_3to5.yaml
name: lever_goal_aware
model:
  push_correlation: on
  grasp_similarity_features: pixels

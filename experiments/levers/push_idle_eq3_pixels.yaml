# Lever (docs/ablations.md): push_idle.yaml + Eq. 3's similarity on the pooled heightmaps
# (model.grasp_similarity_features: pixels, row 5). Row 5 cut the re-grasps of placed objects but
# the policy pushed more (GRASP Q fell on placed objects, and PUSH won those argmaxes); with pushes
# paid only when they singulate, that PUSH value is gone outside clutter.
base: push_idle.yaml
name: lever_push_idle_eq3_pixels
model:
  grasp_similarity_features: pixels

# Lever (docs/ablations.md): Eq. 3's similarity compares the pooled heightmaps instead of the
# randomly initialised trunks' features (model.grasp_similarity_features: pixels), on top of
# push_harmful.yaml. With push_harmful, the failure causes show re-grasps of placed objects as the
# main loss left: the GRASP head must tell a placed object from a misplaced one.
base: push_harmful.yaml
name: lever_eq3_pixels
model:
  grasp_similarity_features: pixels

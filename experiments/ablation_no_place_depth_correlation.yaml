# Correlation ablation (Fig. 9): PLACE Q is the feature similarity alone, no occupancy term of Eq. 4.
base: paper.yaml
name: ablation_no_place_depth_correlation
model:
  weights: imagenet    # as the paper (explicit: every config names its weights)
  eq4:
    occupancy: off

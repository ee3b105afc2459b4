# Correlation ablation (Fig. 8): no Eq. 3 subtraction before the GRASP head.
base: paper.yaml
name: ablation_no_grasp_correlation
model:
  weights: imagenet    # as the paper (explicit: every config names its weights)
  eq3:
    grasp: off

# Correlation ablation (Fig. 8): no Eq. 3 subtraction before the GRASP head.
base: paper.yaml
name: ablation_no_grasp_correlation
model:
  grasp_correlation: off

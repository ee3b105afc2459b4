# Lever (docs/ablations.md): place_outside.yaml + a negative GRASP reward for lifting an object that
# already lies within the completion threshold of its goal (env.rewards.grasp_placed: -0.5; cpu.yaml
# pays it 0.0, the paper 1.0). Chosen after the recipe's seed-1 evaluation on the reporting seed base
# 13000 showed re-grasps of placed objects as 25% of its successful GRASPs at 7 objects and
# regrasp_placed as its first failure cause (so a recipe that took this lever would have to be
# reported on another seed base); measured, like every row, on the tuning seeds. Paid 0.0, such a
# GRASP ranks with a missed one; below it, the GRASP head is told that lifting a placed object is
# worse than trying elsewhere. Row 11: no fewer re-grasps; not in the recipe.
base: place_outside.yaml
name: lever_grasp_placed
env:
  rewards:
    grasp_placed: -0.5

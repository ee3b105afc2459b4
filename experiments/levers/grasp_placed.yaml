# Lever (docs/ablations.md): place_outside.yaml + a negative GRASP reward for lifting an object that
# already lies within the completion threshold of its goal (env.rewards.grasp_placed: -0.5; cpu.yaml
# pays it 0.0, the paper 1.0). With the skip rule the recipe's failed episodes no longer end in loops;
# at 7 objects, re-grasps of placed objects are 25% of its successful GRASPs and regrasp_placed the
# first failure cause. Paid 0.0, such a GRASP ranks with a missed one; below it, the GRASP head is
# told that lifting a placed object is worse than trying elsewhere.
base: place_outside.yaml
name: lever_grasp_placed
env:
  rewards:
    grasp_placed: -0.5

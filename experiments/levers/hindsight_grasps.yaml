# Lever 18: the CPU recipe + hindsight goals for GRASP (rearrange.training.hindsight): beside each GRASP
# transition, the replay stores two copies whose goal image is an earlier nothing-held scene of the same
# episode, rewarded as the env would have rewarded that GRASP for that goal (env.rewards.grasp_placed
# where the lifted object had not moved since). Chosen from the failure causes: the recipe's first cause
# is regrasp_placed, GRASPs of objects already at their goals. Measured on one training seed: 104 of
# 120 tuning episodes against the recipe's 108 and 99 (its two seeds), regrasp_placed 5 against 8 and
# 11, blocked_goal 8 against 3 and 2; on the fresh seed base 19000, 96 against 101 and 103. Not
# adopted (docs/ablations.md, "Hindsight goals for GRASP").
base: ../cpu_recipe.yaml
name: hindsight_grasps
replay:
  hindsight_grasps: 2

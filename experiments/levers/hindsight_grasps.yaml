# Lever row 18 of docs/ablations.md (Levers for the CPU recipe).
# Hindsight goals for GRASP (rearrange.training.hindsight): beside each GRASP transition the replay
# stores copies whose goal image is an earlier nothing-held scene of the same episode, rewarded as
# the env would have rewarded that GRASP for that goal. Not in the recipe.
# Stated over the frozen copy of the CPU recipe it was measured on (recipe_v6.yaml): its own
# change, marked "this lever".
base: recipe_v6.yaml
name: hindsight_grasps
replay:
  hindsight_grasps: 2               # this lever (row 18)

# Generalisation candidate (docs/ablations.md, "Generalisation levers"): shape_features.yaml with a
# PLACE value that learns (issue 34, item 4), fed by PLACE hindsight goals.
# Chosen and measured on the development split only (--protocol ablation, seed base 80000).
base: recipe_v6.yaml
name: learned_place
iterations: 1500                     # shortened for choosing: the recipe's 3500 once adopted
env:
  appearance: mixed                  # as shape_features: half the episodes one colour or look-alikes
model:
  eq3:
    similarity: pixel_shapes         # as shape_features
  eq4:
    height_levels: 7                 # as shape_features
    value: learned                   # this lever: a per-pixel MLP over Eq. 4's inputs added to Eq. 4
replay:
  hindsight_places: true             # this lever: each PLACE again with the scene it produced as the goal

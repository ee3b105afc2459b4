# Generalisation candidate (docs/ablations.md, "Generalisation levers"): the recipe (frozen copy v6)
# trained where colour alone does not tell objects apart, with Eq. 3 and Eq. 4 reading shape.
# Chosen and measured on the development split only (--protocol ablation, seed base 80000).
base: recipe_v6.yaml
name: shape_features
iterations: 1500                     # shortened for choosing: the recipe's 3500 once adopted
env:
  appearance: mixed                  # this lever: half the episodes one colour or look-alikes
model:
  eq3:
    similarity: pixel_shapes         # this lever: Eq. 3 gated by the height profile around objects
  eq4:
    height_levels: 7                 # this lever: Eq. 4 sees heights as kernel responses (decision-time row)

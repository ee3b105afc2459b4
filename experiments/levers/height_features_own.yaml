# Generalisation candidate (docs/ablations.md, "Generalisation levers"): height_features.yaml trained
# in the objects' own colours only (its appearance left at recipe_v6's), to tell what the one-colour
# training episodes add. Chosen and measured on the development split only (--protocol ablation, seed base 80000).
base: recipe_v6.yaml
name: height_features_own
iterations: 1500                     # shortened for choosing: the recipe's 3500 once adopted
model:
  eq3:
    similarity: pixel_heights        # this lever: Eq. 3 on heights as kernel responses (decision-time row)
  eq4:
    height_levels: 7                 # this lever: Eq. 4 on heights as kernel responses (decision-time row)

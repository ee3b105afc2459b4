# Generalisation candidate (docs/ablations.md, "Whose goal is it"): the recipe (frozen copy v6) with
# Eq. 3 and Eq. 4 comparing heights as kernel responses, and the parts that match goal windows back
# against the view: Eq. 4's uncontested own goal, Eq. 3's blockers, Eq. 4's occupancy weighted 2.
# Chosen at decision time on the development split only (--protocol ablation, seed base 80000).
base: recipe_v6.yaml
name: whose_goal
iterations: 1500                     # shortened for choosing; adopted as recipe v7 (cpu_recipe.yaml, 3500)
model:
  eq3:
    similarity: pixel_heights        # Eq. 3 on heights as kernel responses (decision-time row)
    uncontested: true                # this lever: an object on a look-alike's goal is a blocker
  eq4:
    height_levels: 7                 # Eq. 4 on heights as kernel responses (decision-time row)
    own_goal: uncontested            # this lever: the own goal is the best match the held object owns
    occupancy_weight: 2.0            # this lever: another's goal costs more than a look-alike's match earns

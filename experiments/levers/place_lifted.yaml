# Lever (docs/ablations.md): place_fine.yaml + Eq. 4's template and footprint keep only the pixels the
# GRASP lifted (model.place_template: lifted): where the pre-grasp depth heightmap stands above the
# heightmap after the grasp (the arm rests out of view, so that is the held object, seen leaving).
# The recipe's failed episodes repeated one PLACE 15-30 cm from the held object's goal: the window
# template held the neighbours the object was grasped beside, and matched a look-alike arrangement.
base: place_fine.yaml
name: lever_place_lifted
model:
  place_template: lifted

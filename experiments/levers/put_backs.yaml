# Lever (docs/ablations.md): place_lifted.yaml + the env marks, on put_back_mask, the footprint of an
# object that a PLACE put back within 3 cm of where the GRASP before it lifted it, while the 10 x 10 cm
# around it stay unchanged (env.tried_put_backs: true); the actor that skips tried actions
# (policy.skip_tried_radius) skips every GRASP on it.
# The recipe's failed episodes spent 2.6-3 GRASP-PLACE pairs each putting an object back where it was
# (an object 3-5 cm from its goal, which Eq. 3 does not see as placed and Eq. 4 puts back there), and
# re-grasped it 2.5-5 cm from the grasp before: a disc around one grasp point does not cover it.
base: place_lifted.yaml
name: lever_put_backs
env:
  tried_put_backs: true

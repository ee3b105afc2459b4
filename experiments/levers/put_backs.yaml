# Lever (docs/ablations.md): place_lifted.yaml + the env marks, on put_back_mask, the footprint of an
# object that a PLACE put back within 3 cm of where the GRASP before it lifted it, while the 10 x 10 cm
# around it stay unchanged (env.tried_put_backs: true); the actor that skips tried actions
# (policy.skip_tried_radius) skips every GRASP on it.
# The recipe's failed episodes put objects back where they had just grasped them, again and again
# (the put-backs of protocol.md's diagnostics), and re-grasped them a few centimetres from the grasp
# before: a disc around one grasp point does not cover them. Measured: fewer put-backs, as many
# completed episodes (docs/ablations.md, rows 16 and 16').
base: place_lifted.yaml
name: lever_put_backs
env:
  tried_put_backs: true

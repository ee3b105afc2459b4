# Lever (docs/ablations.md): place_lifted.yaml + the env's tried_actions also list a GRASP whose object
# the next PLACE put back within 3 cm of where it was grasped, in every orientation, while the 10 x 10 cm
# around it stay unchanged (env.tried_put_backs: true; the actor skips them with policy.skip_tried_radius).
# The recipe's failed episodes spent 2.7 GRASP-PLACE pairs each putting an object back where it was
# (an object 3-5 cm from its goal, which Eq. 3 does not see as placed and Eq. 4 puts back there), and
# a put-back moves the object enough that the whole scene no longer looks like one already seen.
base: place_lifted.yaml
name: lever_put_backs
env:
  tried_put_backs: true

# Lever (docs/ablations.md): place_outside.yaml + 3-7-object general training scenes
# (env.num_objects_max: 7). The recipe's failures concentrate at 6-7 objects (blocked goals, re-grasps
# of placed objects), counts that its 3-5-object training never shows.
base: place_outside.yaml
name: lever_objects_3to7
env:
  num_objects_max: 7

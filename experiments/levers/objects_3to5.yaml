# Lever (docs/ablations.md): train on general scenes of 3, 4 and 5 objects (by scenario seed)
# instead of 3 only (the paper trains on 5), on top of push_harmful.yaml. Same iteration budget.
base: push_harmful.yaml
name: lever_objects_3to5
env:
  num_objects: 3
  num_objects_max: 5

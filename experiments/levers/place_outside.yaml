# Lever (docs/ablations.md): skip_tried.yaml + Eq. 4's occupancy term counts the cells beyond the
# heightmap as forbidden (model.place_outside_forbidden: true). With them free, a PLACE that hangs
# half over the workspace's edge looks half as occupied as it is: 12 of row 9's 192 PLACEs landed
# within 5 pixels of the edge, where the objects were then grasped and missed again; 3 of 170 with
# this lever (row 10).
base: skip_tried.yaml
name: lever_place_outside
model:
  place_outside_forbidden: true

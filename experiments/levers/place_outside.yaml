# Lever (docs/ablations.md): skip_tried.yaml + Eq. 4's occupancy term counts the cells beyond the
# heightmap as forbidden (model.place_outside_forbidden: true). With them free, a PLACE that hangs
# half over the workspace's edge looks half as occupied as it is: with the skip rule on, 14 of the
# 183 PLACEs of the recipe's seed-0 policy on 20 general-7 episodes (seed base 5000) landed within
# 5 pixels of the edge, where the objects were then grasped and missed again; with this lever, 1.
base: skip_tried.yaml
name: lever_place_outside
model:
  place_outside_forbidden: true

# Lever (docs/ablations.md): objects_3to7.yaml + Eq. 4 on finer cells: the pooled heightmaps it matches
# in have 4 x 4-pixel cells (1.4 cm at 128 px) instead of the trunks' 8 x 8 (2.8 cm), with a 5-cell
# template (7 cm) instead of 3 cells (8.4 cm). The recipe's PLACEs land a median 1.2-1.9 cm from their
# goals and 10-26% beyond 5 cm; a placed object left a few centimetres off then covers a neighbour's
# goal (blocked_goal) or looks misplaced to Eq. 3 (regrasp_placed).
base: objects_3to7.yaml
name: lever_place_fine
model:
  place_pixel_stride: 4
  place_crop_cells: 5

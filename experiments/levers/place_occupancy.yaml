# Lever (docs/ablations.md): put_backs.yaml + Eq. 4's occupancy term weighted 3 instead of the
# paper's 1 (model.place_occupancy_weight: 3.0). The recipe's failed episodes placed a held object on
# a look-alike's spot, beside or on the look-alike itself: its template match outweighed the overlap.
# No weight depends on it, so it was measured on the recipe's trained checkpoint
# (rearrange eval --place-occupancy-weight 3): more PLACEs far from their goals, not adopted.
base: put_backs.yaml
name: lever_place_occupancy
model:
  place_occupancy_weight: 3.0

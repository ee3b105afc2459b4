# Lever (docs/ablations.md, row 21): place_colours.yaml + Eq. 4's lifted template with a one-cell ring
# of bare table around the object (model.place_template: outlined;
# rearrange.modules.correlation.outlined_template): the lifted template compares only the held
# object's cells, so a larger object of the same colour matches it as well as its own goal does (a
# 4 cm hexagonal prism matched a 5 cm T-block of a close colour in full). No weight depends on it,
# so it was first measured on the recipe's checkpoint (rearrange eval --place-template outlined).
base: place_colours.yaml
name: lever_place_outlined
model:
  place_template: outlined

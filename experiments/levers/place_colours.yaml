# Lever (docs/ablations.md, row 20): place_lifted.yaml + Eq. 4 sees colour as Gaussian-kernel
# responses to a grid of 6 x 6 x 6 prototype colours (model.place_colour_levels: 6;
# rearrange.modules.backbones.colour_kernels) instead of the three normalised RGB channels.
# The recipe's failed episodes mostly left misplaced an object with a look-alike, and its PLACEs put
# held objects on a look-alike's goal (protocol.md's "PLACEs at another's goal"): two saturated
# colours of a similar hue give centred RGB cells whose cosine stays near 1, so Eq. 4 matched the
# held object to the other's goal about as well as to its own. No weight depends on it, so it was
# first measured on the recipe's checkpoint (rearrange eval --decision model.place_colour_levels=6).
base: place_lifted.yaml
name: lever_place_colours
model:
  place_colour_levels: 6

# Lever (docs/ablations.md): place_outside.yaml + discounted targets (loss.gamma: 0.5, VPG's, with
# TorchRL's soft-updated target network), so that a GRASP or PUSH that clears the way sees the value
# of what follows: the recipe's first failure cause is a goal left covered by another object
# (blocked_goal), which no immediate reward pays to clear.
base: place_outside.yaml
name: lever_discounted
loss:
  gamma: 0.5

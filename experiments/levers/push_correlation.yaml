# Lever (docs/ablations.md): a goal-aware PUSH head (model.push_correlation: Eq. 3's subtraction
# before the PUSH head too), on top of push_harmful.yaml's reward: without the goal in its input the
# PUSH head cannot tell a placed object from a misplaced one, whatever the reward says.
base: push_harmful.yaml
name: lever_push_correlation
model:
  push_correlation: on

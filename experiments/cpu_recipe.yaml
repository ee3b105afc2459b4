# The CPU recipe: the strongest lever rows of docs/ablations.md together, trained longer.
# - env.rewards.push_harmful: 0.0 (levers/push_harmful.yaml, row 2): no reward for a PUSH that knocks
#   a placed object off its goal or pushes an object out of the workspace; the failure causes put such
#   pushes first among experiments/cpu.yaml's losses;
# - 3-5-object general training scenes (levers/objects_3to5.yaml, row 4; the paper trains on 5);
# - 3500 iterations instead of 1500: GRASP success was still rising at 1500 (docs/figures/learning_curves.png),
#   and 3500 fit in the hour of this 2-core CPU (docs/reproduction.md gives the measured time).
# Everything else is experiments/cpu.yaml (its header says what that reduces from the paper, and why).
base: levers/objects_3to5.yaml
name: cpu_recipe
iterations: 3500

# The paper's setting cut to a 2-core CPU (docs/reproduction.md has its training and evaluation times).
# What is reduced or changed, and why:
# - backbone resnet18 instead of densenet121: far cheaper per trunk (docs/reproduction.md has the costs),
#   randomly initialised (weights: null) where the paper uses ImageNet weights;
# - fast rotation mode: trunks run once per quarter-turn frame instead of 16 times per decision;
# - 128 x 128 heightmaps (3.5 mm cells; trunks need a multiple of 32) instead of 224 x 224:
#   3x fewer pixels for trunks and heads;
# - 8 rotations instead of 16: half the head work, still 45-degree steps for grasps;
# - feature_stride 8 instead of 32: the trunks stop after resnet18's second stage, so a feature cell
#   is 8 px = 2.8 cm instead of 11 cm (a 128 px map has 16 x 16 cells, not 4 x 4). At stride 32 the
#   Eq. 4 template (3 x 3 cells) spans most of the workspace, too coarse to land a PLACE within 5 cm
#   (and at stride 8 the trunks are cheaper);
# - Eq. 4 matches in the pooled colour and depth heightmaps (model.eq4.features: pixels), not in
#   the trunks' features: without ImageNet weights (no downloads here) the trunks start random, and
#   a random ResNet18's PLACE argmax lands far less often within 5 cm of the goal than the pixels'
#   (docs/reproduction.md); training the shared trunks (mostly on GRASP) made it worse;
# - no GRASP reward for lifting an object that already lies at its goal (env.rewards.grasp_placed):
#   with the paper's reward the policy kept re-grasping placed objects until the step limit;
# - 3-object scenes: shorter episodes, so the ~1500 iterations see more completions;
# - a smaller replay buffer (1500), which also keeps checkpoints small.
base: paper.yaml
name: cpu
iterations: 1500
device: cpu
checkpoint_every: 100
env:
  num_objects: 3
  heightmap_pixels: 128
  rewards:
    grasp_placed: 0.0
model:
  backbone: resnet18
  weights: null          # random initialisation: no ImageNet weights reach these machines
  feature_stride: 8
  eq4:
    features: pixels
  mode: fast
  num_rotations: 8
  fast_frames: 4
optim:
  name: adam
  lr: 0.0001
  weight_decay: 0.00002
replay:
  capacity: 1500
  batch_size: 4
exploration:
  eps_init: 0.5
  eps_end: 0.1
  anneal_iterations: 1000
logging:
  image_every: 250

# The paper's setting (Sec. IV-B): ImageNet-pretrained DenseNet121 trunks, both correlation terms on,
# 16 rotations, 224 x 224 heightmaps, 3000 iterations on 5-object general scenes. Meant for a GPU.
# The ImageNet weights cannot be downloaded by rearrange: without the file, `rearrange train` stops
# at once (exit 2) and names the file to place and where ($TORCH_HOME/hub/checkpoints/).
# Departures from the paper, where it is silent or this project decided (docs/paper-to-code.md):
# - the rewards and labels of docs/paper-to-code.md: PLACE reward = Eq. 1 with the sign the text
#   gives (positive when objects move closer); labels are the immediate reward (gamma = 0);
# - TD-error-prioritized replay (VPG's), batches of the newest transition plus one replay;
# - exploration: epsilon-greedy annealed from 0.5 to 0.1 over 2000 iterations (VPG's schedule).
name: paper
iterations: 3000
device: auto
checkpoint_every: 100
env:
  scenario: general
  num_objects: 5
  heightmap_pixels: 224
model:
  backbone: densenet121
  weights: imagenet      # torchvision's IMAGENET1K_V1 file in $TORCH_HOME/hub/checkpoints
  mode: faithful
  num_rotations: 16
  eq3:
    grasp: on
  eq4:
    occupancy: on
replay:
  capacity: 3000
  batch_size: 2
exploration:
  eps_init: 0.5
  eps_end: 0.1
  anneal_iterations: 2000

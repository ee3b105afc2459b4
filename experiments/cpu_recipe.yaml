# The CPU recipe: experiments/cpu.yaml (whose header says what it reduces from the paper, and why)
# with the lever rows of docs/ablations.md ("Levers for the CPU recipe") that measured best, trained
# longer. Each change below names its row; `rearrange config show experiments/cpu_recipe.yaml --diff
# experiments/cpu.yaml` prints exactly these.
base: cpu.yaml
name: cpu_recipe
iterations: 3500                     # trained longer: within the hour of a 2-core CPU (docs/reproduction.md)
env:
  num_objects_max: 7                 # 3-7-object training scenes: failures concentrate at 6-7 (row 12)
  rewards:
    push_harmful: 0.0                # no pay for pushing a placed object off its goal or out of view (row 2)
    push_idle: 0.0                   # a PUSH is paid only when it singulates (row 7)
model:
  eq3:
    similarity: pixel_heights        # Eq. 3 on the pooled heightmaps, heights as kernel responses (rows 8; generalisation)
    uncontested: true                # an object standing on a look-alike's goal is a blocker ("Whose goal is it")
    free_goal_claims: true           # ... and so is one that a free goal claims ("Free goals claim their objects")
    blocker_frames: first            # ... found once per decision and turned with the view (same section)
  eq4:
    outside_forbidden: true          # Eq. 4 counts the cells beyond the workspace as occupied (row 10)
    pixel_stride: 4                  # Eq. 4 on 4 x 4-pixel (1.4 cm) cells instead of the trunks' 8 x 8 (row 14)
    crop_cells: 5                    # ... with a 5-cell (7 cm) template (row 14)
    colour_levels: 6                 # colour as kernel responses to 216 prototype colours (row 20)
    template: outlined               # the pixels the GRASP lifted, ringed by bare table (rows 15, 21)
    height_levels: 13                # heights as kernel responses too, 5 mm apart (generalisation; "Finer height kernels in Eq. 4")
    own_goal: uncontested            # the own goal is the best match the held object owns ("Whose goal is it")
    occupancy_weight: 2.0            # another's goal costs more than a look-alike's match earns ("Whose goal is it")
policy:
  skips:
    tried_radius: 0.02               # no repeat, within 2 cm, of an action taken from a like-looking scene (row 9)

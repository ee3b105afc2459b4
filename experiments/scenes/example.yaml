# A scene file (docs/scenes.md): two concave mesh blocks, a convex one and a built-in cube.
# rearrange demo --scene experiments/scenes/example.yaml --out outputs/example.mp4
version: 1                        # the schema version (required)
max_steps: 24                     # optional: primitives before truncation; default the env's (6 per object)
completion_threshold: 0.05        # optional (m); default the env's
objects:
  - mesh: meshes/u_55x45.obj      # relative to this file: OBJ, STL, PLY or GLB
    scale: 1.0                    # mesh units -> metres (optional, default 1)
    color: [0.31, 0.47, 0.65]     # RGB in [0, 1] (optional)
    initial: {position: [0.02, -0.11, 0.016], euler: [0.0, 0.0, 3.14]}
    goal:    {position: [0.10, 0.05, 0.016], euler: [0.0, 0.0, 0.5]}
  - mesh: meshes/l_55x40.obj
    color: [0.85, 0.35, 0.2]
    initial: {position: [0.12, 0.12, 0.0185], euler: [0.0, 0.0, -0.6]}
    goal:    {position: [-0.05, 0.14, 0.0185], euler: [0.0, 0.0, 1.2]}
  - mesh: meshes/cylinder_40.obj
    color: [0.3, 0.75, 0.35]
    initial: {position: [-0.13, -0.02, 0.0235]}       # euler defaults to [0, 0, 0]
    goal:    {position: [0.02, -0.13, 0.0235]}
  - family: cube                  # or a built-in family with its dimensions in metres
    size: [0.04, 0.04, 0.04]
    color: [0.95, 0.8, 0.2]
    mass: 0.05                    # kg (optional; default: density 1000 kg/m^3)
    friction: 1.2                 # static friction coefficient (optional; default 1.0)
    initial: {position: [-0.1, 0.08, 0.001]}
    goal:    {position: [-0.12, -0.1, 0.001], euler: [0.0, 0.0, 0.8]}

# A tiny CPU sweep over the correlation switches, to check the sweep machinery end to end.
name: cpu_smoke
runs:
  - config: ../cpu.yaml
grid:
  model.eq3.grasp: [true, false]
overrides: [iterations=4, checkpoint_every=2, logging.wandb=disabled, env.num_objects=2,
            env.heightmap_pixels=64, model.num_rotations=4, model.fast_frames=1, replay.batch_size=2]

# The levers of docs/ablations.md, each a cpu.yaml run of the same budget, for the ablation protocol:
#   rearrange sweep experiments/sweeps/cpu_levers.yaml
#   rearrange eval --checkpoint runs/sweep_cpu_levers/<run> --protocol ablation --episodes 10 --seed 5000
name: cpu_levers
runs:
  - config: ../cpu.yaml
  - config: ../levers/push_harmful.yaml
  - config: ../levers/push_correlation.yaml
  - config: ../levers/objects_3to5.yaml
  - config: ../levers/eq3_pixels.yaml
  - config: ../levers/goal_aware.yaml
  - config: ../levers/push_idle.yaml
  - config: ../levers/push_idle_eq3_pixels.yaml
  - config: ../levers/skip_tried.yaml
  - config: ../levers/place_outside.yaml
  - config: ../levers/grasp_placed.yaml
  - config: ../levers/objects_3to7.yaml
  - config: ../levers/discounted.yaml
  - config: ../levers/place_fine.yaml
  - config: ../levers/place_lifted.yaml
  - config: ../levers/put_backs.yaml

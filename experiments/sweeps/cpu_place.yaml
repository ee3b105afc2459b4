# This project's two additions to the paper on the CPU setting, one at a time against cpu.yaml:
# what Eq. 4 matches in (model.eq4.features) and the GRASP reward for lifting a placed object
# (env.rewards.grasp_placed: the paper's 1.0 against cpu.yaml's 0.0). Four cpu.yaml runs
# (docs/ablations.md):  rearrange sweep experiments/sweeps/cpu_place.yaml
name: cpu_place
runs:
  - config: ../cpu.yaml
  - config: ../cpu.yaml
    overrides: [name=cpu_place_frozen, model.eq4.features=frozen]
  - config: ../cpu.yaml
    overrides: [name=cpu_place_shared, model.eq4.features=shared]
  - config: ../cpu.yaml
    overrides: [name=cpu_grasp_placed_rewarded, env.rewards.grasp_placed=1.0]

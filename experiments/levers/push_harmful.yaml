# Lever (docs/ablations.md): no reward for a PUSH that knocks a placed object off its goal or pushes
# an object out of the workspace (env.rewards.push_harmful; the paper pays such pushes 0.5 like any
# other). The failure causes put these pushes first among the CPU recipe's losses.
base: ../cpu.yaml
name: lever_push_harmful
env:
  rewards:
    push_harmful: 0.0

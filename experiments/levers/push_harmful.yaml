# Lever row 2 of docs/ablations.md (Levers for the CPU recipe).
# No reward for a PUSH that knocks a placed object off its goal or pushes an object out of the
# workspace (env.rewards.push_harmful; the paper pays such pushes 0.5 like any other).
# Stated over experiments/cpu.yaml: every key it changes, each marked with the lever row that
# introduced it; its own change is marked "this lever".
base: ../cpu.yaml
name: lever_push_harmful
env:
  rewards:
    push_harmful: 0.0               # this lever (row 2)

"""Feature-based multi-action tabletop rearrangement on TorchRL + ManiSkill3."""

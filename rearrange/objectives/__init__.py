"""The loss: per-primitive masked Huber TD at the executed action only (Eq. 2), a TorchRL LossModule."""

from rearrange.objectives.loss import RearrangementLoss, huber_loss

__all__ = ["RearrangementLoss", "huber_loss"]

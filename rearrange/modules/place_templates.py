"""Eq. 4's template: which part of the pre-grasp view the PLACE head matches against the goal.

The paper cuts a crop window of features around the grasp pixel and matches all of it
(``WindowTemplate``). A template part decides two things, and ``PlaceHead`` does the rest of Eq. 4
the same way for every part:

- ``held_pixels(grasp_depth, depth, height)``: which pixels of the pre-grasp view are the held
  object ([N, 1, H, W] in [0, 1], or None for the whole window), and the depth heightmap that the
  occupancy term's footprint is cut from;
- ``weigh(templates, held, grasp_features, frames, rows, cols, crop_cells)``: the template crops
  [N, R, C, c, c] and their per-cell weights [N, R, c, c] (None: every cell alike) that
  ``template_similarity`` compares with the goal.

``PLACE_TEMPLATE_PARTS`` names them for configs (``Eq4Config.template``). A new template is a
new part here, with its own test and a row in ``docs/ablations.md``.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from rearrange.modules.correlation import lifted_mask, outlined_template
from rearrange.modules.rotations import RotationFrames, sample_patches


class WindowTemplate:
    """The paper's template: the whole crop window around the grasp pixel, neighbours included."""

    name = "window"

    def held_pixels(self, grasp_depth: torch.Tensor, depth: torch.Tensor, height: float):
        return None, grasp_depth

    def weigh(self, templates, held, grasp_features, frames: RotationFrames, rows, cols, crop_cells: int):
        return templates, None


class LiftedTemplate(WindowTemplate):
    """The pixels the GRASP lifted (``lifted_mask``: the held object alone, seen leaving the table)
    weigh the template's cells and cut the footprint, so that Eq. 4 compares the object and not its
    former surroundings. A sample where nothing was seen to leave keeps the window's template and
    footprint."""

    name = "lifted"

    def held_pixels(self, grasp_depth: torch.Tensor, depth: torch.Tensor, height: float):
        held = lifted_mask(grasp_depth, depth, height)
        lifted_something = held.flatten(1).any(dim=1).view(-1, 1, 1, 1)
        return held, torch.where(lifted_something, grasp_depth * held, grasp_depth)

    def weigh(self, templates, held, grasp_features, frames: RotationFrames, rows, cols, crop_cells: int):
        """Each template cell weighed by the share of its pixels that the grasp lifted: the held
        pixels pooled to feature cells and cropped as the templates are ([N, R, c, c])."""
        num_frames, cells = grasp_features.shape[1], grasp_features.shape[-2]
        held_cells = F.adaptive_avg_pool2d(frames.to_frames(held).flatten(0, 1), (cells, cells))
        held_cells = held_cells.view(held.shape[0], num_frames, 1, cells, cells)
        masks = torch.cat(
            [
                sample_patches(held_cells[:, a], rows[:, a], cols[:, a], crop_cells, frames.step_angles)
                for a in range(num_frames)
            ],
            dim=1,
        )[:, :, 0]
        # nothing lifted in a template's window: that template is the whole window
        empty = masks.flatten(2).sum(-1, keepdim=True).unsqueeze(-1) < 1e-3
        return templates, torch.where(empty, torch.ones_like(masks), masks)


class OutlinedTemplate(LiftedTemplate):
    """The lifted template with a one-cell ring of bare table around the object (``outlined_template``),
    so that the match also asks for the object's outline: a larger object of the same colour no
    longer matches the held one in full. The table is each frame's median cell of the pre-grasp
    features (most of a tabletop view is bare table)."""

    name = "outlined"

    def weigh(self, templates, held, grasp_features, frames: RotationFrames, rows, cols, crop_cells: int):
        templates, masks = super().weigh(templates, held, grasp_features, frames, rows, cols, crop_cells)
        table = grasp_features.flatten(-2).median(dim=-1).values  # [N, F, C]
        table = table.repeat_interleave(frames.steps_per_frame, dim=1)  # [N, R, C], as the templates
        return outlined_template(templates, masks, table)


PLACE_TEMPLATE_PARTS = {part.name: part for part in (WindowTemplate, LiftedTemplate, OutlinedTemplate)}
"""``Eq4Config.template`` -> its part (``rearrange.modules.config.PLACE_TEMPLATES`` lists the names)."""

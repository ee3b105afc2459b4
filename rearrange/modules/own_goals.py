"""Whose goal a goal window is: matched back against the view, the object that matches it best.

Neither Eq. 3 nor Eq. 4 asks which object a goal region belongs to; each compares one object (or
one location) with the goal. Where two objects look alike (one colour, similar heights), that
comparison cannot tell them apart, and two failures follow:

- Eq. 4's occupancy term forbids the cells occupied now and those occupied in the goal, except the
  held object's own goal (``correlation.forbidden_cells``), which is where its template matches
  best (``correlation.own_goal_footprint``: a sharp softmax over (k, p)). That best match can be a
  look-alike's goal: the look-alike's goal is then forgiven, the held object's own forbidden, and
  the PLACE lands on the look-alike's goal.
- Eq. 3 weakens the features of an object that looks like the goal where it stands. An object
  standing on a look-alike's goal looks placed: it is never lifted, and the look-alike's goal
  stays blocked.

The parts here ask the question the other way round: the goal window at a location (cut to a
footprint and a one-cell ring, so that the outline counts) is matched back in all R orientations
against a view (``match_back``), and the object there is its owner only if no other object in the
view matches it better by more than a margin. No segmentation: "an object" is a window of pooled
heightmaps, "the held object" the pixels the GRASP lifted (``correlation.lifted_mask``).

- Eq. 4's own goal (``Eq4Config.own_goal``): ``BestMatch`` (``"best"``, the template's best match,
  as always here) or ``UncontestedMatch`` (``"uncontested"``): the best of the template's matches
  that the held object owns in the pre-grasp view. A part is called as
  ``part(similarity, footprints, evidence)`` (``evidence`` None unless its ``needs_evidence``)
  with ``similarity`` [N, R, ho, wo] (Eq. 4's similarity
  on the occupancy grid), ``footprints`` [N, R, m, m] (the held object's, turned by theta_k) and
  ``OwnGoalEvidence``, and returns the similarity to locate the own goal from ([N, R, ho, wo], -inf
  where left out) and whether an own goal was found ([N] bool).
- Eq. 3's blockers (``Eq3Config.uncontested``): ``UncontestedSimilarity`` wraps Eq. 3's similarity
  source and adds a map of the objects that stand where the goal shows another object in view
  better (``blocking_cells``; ``RIVAL_RULES``, ``Eq3Config.rivals``: ``any_rival``, any other object,
  or ``preferring_rivals``, those no other goal shows better) and, with ``Eq3Config.free_goal_claims``,
  of those that a goal nobody stands on claims (``CLAIM_RULES``: ``free_goal_claimants``, of the
  objects standing on goal cells, or ``free_goal_owners``, of any object in view); Eq. 3's similarity
  is 0 on them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from rearrange.modules.correlation import FEATURE_NORMALISATIONS, template_similarity
from rearrange.modules.feature_cache import FeatureCache
from rearrange.modules.rotations import RotationFrames, rotate, rotation_angles, sample_patches


@dataclass(frozen=True)
class OwnGoalEvidence:
    """What an own-goal part may look at besides Eq. 4's similarity (``PlaceHead`` builds it).

    grasp_features, goal_features: [N, F, C, h, w], normalised as the template match compares them;
    held: [N, 1, H, W] in [0, 1], the pixels the GRASP lifted, or None (the window template: a crop
    window around the grasp pixel); grasp_pixel: int64 [N, 3]; frames: the ``RotationFrames`` of the
    features; crop_cells: the template's side in feature cells.
    """

    grasp_features: torch.Tensor
    goal_features: torch.Tensor
    held: torch.Tensor | None
    grasp_pixel: torch.Tensor
    frames: RotationFrames
    crop_cells: int


class BestMatch:
    """The own goal is the template's best match, wherever it is."""

    name = "best"
    needs_evidence = False

    def __call__(self, similarity, footprints, evidence: OwnGoalEvidence | None):
        return similarity, torch.ones(similarity.shape[0], dtype=torch.bool, device=similarity.device)


class UncontestedMatch:
    """The best of the template's matches that the held object owns in the pre-grasp view.

    For each of the best ``candidates`` matches (k, p) in turn, the goal window at p, cut to the held
    object's footprint turned by theta_k, is matched back against the pre-grasp view (``back_matches``):
    its best match on the held object itself against its best match elsewhere. A candidate that
    another object matches better by more than ``margin`` is another's goal: its neighbourhood (about
    a template's window) is left out, every k, and the next is tried. None uncontested: the held
    object's goal is not in sight or is taken, and no goal cell is forgiven.
    """

    name = "uncontested"
    needs_evidence = True

    def __init__(self, candidates: int = 8, margin: float = 0.05):
        self.candidates = candidates
        self.margin = margin

    def __call__(self, similarity, footprints, evidence: OwnGoalEvidence | None):
        if evidence is None:
            raise ValueError(
                "the uncontested own goal matches goal windows back against the pre-grasp view: give evidence"
            )
        n, rotations, grid_h, grid_w = similarity.shape
        scores = similarity.clone()
        found = torch.zeros(n, dtype=torch.bool, device=similarity.device)
        own_region, rival_region = held_and_rival_cells(evidence)
        lifted = own_region.flatten(1).any(dim=1)
        if not bool(lifted.any()):  # nothing held (e.g. the PLACE map of a step that GRASPs): no goal
            return similarity, found
        # a goal's matches spread over about the template's window: a contested one leaves out that much
        radius = footprints.shape[-1] // 2 + 1
        for _ in range(self.candidates):
            best = scores.flatten(1).argmax(dim=1)
            k, cell = best // (grid_h * grid_w), best % (grid_h * grid_w)
            row, col = cell // grid_w, cell % grid_w
            own, rival = back_matches(evidence, footprints, k, row, col, (grid_h, grid_w), own_region, rival_region)
            found |= lifted & (rival <= own + self.margin)
            # a contested candidate's neighbourhood is another's goal: leave it out, every k
            drop = (~found).view(-1, 1, 1) & square_around(row, col, radius, (grid_h, grid_w))
            scores = scores.masked_fill(drop[:, None], float("-inf"))
            if bool((found | ~lifted).all()):
                break
        # a sample with no uncontested candidate keeps finite scores (its stamp is dropped by ``found``)
        scores = torch.where(found.view(-1, 1, 1, 1), scores, similarity)
        return scores, found


def held_and_rival_cells(evidence: OwnGoalEvidence):
    """Frame-0 feature cells whose windows are centred on the held object (grown by one cell) and
    those far enough from it (by half a template) to be some other object's: [N, h, w] bool each."""
    frames, cells = evidence.frames, evidence.grasp_features.shape[-2]
    if evidence.held is not None:
        held = frames.to_frames(evidence.held)[:, 0]  # [N, 1, Hc, Wc]
        held_cells = F.adaptive_max_pool2d(held, (cells, cells))[:, 0] > 0
    else:  # the window template: the crop window around the grasp pixel
        rows, cols = frames.points_in_frames(evidence.grasp_pixel[:, 1], evidence.grasp_pixel[:, 2])
        per_cell = frames.canvas[0] / cells
        grid = torch.arange(cells, device=evidence.grasp_pixel.device)
        half = evidence.crop_cells // 2
        r = ((rows[:, 0] + 0.5) / per_cell - 0.5).round().view(-1, 1, 1)
        c = ((cols[:, 0] + 0.5) / per_cell - 0.5).round().view(-1, 1, 1)
        held_cells = ((grid.view(1, -1, 1) - r).abs() <= half) & ((grid.view(1, 1, -1) - c).abs() <= half)
    held_cells = held_cells.float().unsqueeze(1)
    own = F.max_pool2d(held_cells, 3, stride=1, padding=1)[:, 0] > 0
    half = evidence.crop_cells // 2
    near = F.max_pool2d(held_cells, 2 * half + 1, stride=1, padding=half)[:, 0] > 0
    return own, ~near


def back_matches(evidence: OwnGoalEvidence, footprints, k, row, col, grid_size, own_region, rival_region):
    """The goal window at occupancy cell (row, col) [N], cut to footprint k [N] and a one-cell ring,
    matched in all R orientations against the pre-grasp view: its best cosine on the held object and
    elsewhere, [N] each (-1 where a region is empty)."""
    frames, crop = evidence.frames, evidence.crop_cells
    n, height = footprints.shape[0], frames.height
    goal, pre_grasp = evidence.goal_features[:, 0], evidence.grasp_features[:, 0]  # frame 0: the heightmap's
    per_cell = frames.canvas[0] / goal.shape[-2]
    # the candidate's pixel, then its float cell in frame 0
    pixel_rows = (row.float() + 0.5) * height / grid_size[0] - 0.5
    pixel_cols = (col.float() + 0.5) * height / grid_size[1] - 0.5
    frame_rows, frame_cols = frames.points_in_frames(pixel_rows, pixel_cols)
    cell_rows = (frame_rows[:, 0] + 0.5) / per_cell - 0.5
    cell_cols = (frame_cols[:, 0] + 0.5) / per_cell - 0.5
    footprint = footprints[torch.arange(n, device=k.device), k].unsqueeze(1)  # [N, 1, m, m]
    mask = F.interpolate(footprint, size=(crop, crop), mode="bilinear", align_corners=False) > 0.5
    match = match_back(goal, pre_grasp, cell_rows, cell_cols, mask.float(), frames.num_rotations)
    return region_best(match, own_region), region_best(match, rival_region)


def match_back(goal, view, rows, cols, masks, num_rotations: int) -> torch.Tensor:
    """How well the goal window at each (float) cell (rows, cols) [B] matches each window of ``view``.

    The c x c window of ``goal`` [B, C, h, w] there, weighed by ``masks`` [B, 1, c, c] grown by a
    one-cell ring (the outline counts), turned by each of the R orientations and compared
    (``template_similarity``) with every window of ``view`` [B, C, h, w]: the best over the R, [B, h, w].
    """
    crop = masks.shape[-1]
    window = sample_patches(goal, rows, cols, crop, [0.0])[:, 0]  # [B, C, c, c]
    masks = F.max_pool2d(masks, 3, stride=1, padding=1)
    # turn the cut window by every orientation: crops of it laid on a bare canvas
    canvas = F.pad(torch.cat([window * masks, masks], dim=1), (crop,) * 4)
    centre = torch.full((goal.shape[0],), float(canvas.shape[-1] // 2), device=canvas.device)
    turned = sample_patches(canvas, centre, centre, crop, rotation_angles(num_rotations))
    return template_similarity(turned[:, :, :-1], view, turned[:, :, -1]).amax(dim=1)


def square_around(row, col, radius: int, size) -> torch.Tensor:
    """The cells within ``radius`` (Chebyshev) of (row, col) [B] on a ``size`` grid: [B, h, w] bool."""
    rows = torch.arange(size[0], device=row.device).view(1, -1, 1)
    cols = torch.arange(size[1], device=row.device).view(1, 1, -1)
    return ((rows - row.view(-1, 1, 1)).abs() <= radius) & ((cols - col.view(-1, 1, 1)).abs() <= radius)


def region_best(match: torch.Tensor, region: torch.Tensor) -> torch.Tensor:
    """The best of ``match`` [B, h, w] over the cells of ``region`` [B, h, w] (bool): [B], -1 if none."""
    return torch.where(region, match, match.new_tensor(-1.0)).flatten(1).amax(dim=1)


class UncontestedSimilarity(nn.Module):
    """An Eq. 3 similarity source (``inner``'s maps) with a last map of blockers, where s is 0.

    The blockers (``blocking_cells``, in ``features``, Eq. 4's pooled heightmaps, of the current view
    and the goal) are objects standing where the goal shows another object in view better than
    them by more than ``margin`` (``rivals``: a rule of ``RIVAL_RULES``, which objects may; None:
    any other): the GRASP head sees them as any misplaced object. With
    ``claims`` (a rule of ``CLAIM_RULES``, or None), also the objects that a goal nobody stands on
    claims. ``first_frame_turned``: a decision finds them in its frame 0 and turns the map into the other
    frames (``Eq3Config.blocker_frames="first"``). The map is at
    the inner maps' cells, 1 on a blocker's cells (0 beyond the map, so that a map turned with zero
    padding leaves the corners as they were).
    """

    own_features = True

    def __init__(
        self,
        inner,
        features,
        occupancy_height: float,
        num_rotations: int,
        crop_cells: int,
        margin: float = 0.05,
        candidates: int = 12,
        centred: bool = True,
        claims=None,
        first_frame_turned: bool = False,
        rivals=None,
    ):
        super().__init__()
        self.inner, self.features = inner, features
        self.claims, self.first_frame_turned = claims, first_frame_turned
        self.rivals = any_rival if rivals is None else rivals
        self.tallest = TallestPixels(features.stride)
        self.occupancy_height, self.num_rotations, self.crop_cells = occupancy_height, num_rotations, crop_cells
        self.margin, self.candidates = margin, candidates
        self.normalise = FEATURE_NORMALISATIONS[centred]
        self.goal_cache, self.tallest_goal_cache = FeatureCache(), FeatureCache()

    def goal_features(self, shared, compute):
        return self.inner.goal_features(shared, compute)

    def compared_maps(self, compute) -> list:
        maps = self.inner.compared_maps(compute)
        if not maps:
            raise ValueError(
                "an uncontested Eq. 3 similarity needs maps of its own (eq3.similarity other than 'shared')"
            )
        views = (
            compute(self.features, "current", None),
            compute(self.features, "goal", self.goal_cache),
            compute(self.tallest, "current", None),
            compute(self.tallest, "goal", self.tallest_goal_cache),
        )
        return maps + [_per_view(self.blockers, maps[0], *views, first_frame_turned=self.first_frame_turned)]

    def blockers(self, similarity_maps, current, goal, tallest_now, tallest_goal) -> torch.Tensor:
        """[B, C', h, w] (the inner current maps: the output's size), features [B, C, h', w'] and their
        cells' tallest pixels [B, 1, h', w'], now and in the goal -> [B, 1, h, w] in {0, 1}: 1 on blockers."""
        occupied_now = tallest_now[:, 0] > self.occupancy_height
        occupied_goal = tallest_goal[:, 0] > self.occupancy_height
        current, goal = self.normalise(current), self.normalise(goal)
        views = (current, goal, occupied_now, occupied_goal, self.crop_cells, self.num_rotations)
        blockers, standing_matches = contested_cells(*views, self.margin, self.candidates, self.rivals)
        if self.claims is not None:
            blockers |= self.claims(*views, self.margin, self.candidates, standing_matches)
        size = similarity_maps.shape[-2:]
        return F.adaptive_max_pool2d(blockers.float().unsqueeze(1), size)

    def reset(self) -> None:
        self.inner.reset()
        self.goal_cache.clear()
        self.tallest_goal_cache.clear()


class TallestPixels(nn.Module):
    """An extractor of the height of each cell's tallest pixel: depth [N, 1, H, W] m -> [N, 1, H/s, W/s]."""

    def __init__(self, stride: int):
        super().__init__()
        self.stride = stride

    def is_deterministic(self) -> bool:
        return True

    def weights_changed(self) -> None:
        """No weights to re-read."""

    def state_key(self) -> tuple:
        return ("tallest pixels", self.stride)

    def forward(self, color: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
        return F.max_pool2d(depth, self.stride)


def _per_view(fn, *maps, first_frame_turned: bool = False):
    """``fn`` on flat [B, ...] maps, for ``forward``'s [N, F, ...] maps and ``executed_values``' (maps, rows).

    ``first_frame_turned``: ``forward``'s frames are the view turned by -2 pi f / F in quarter turns
    (the fast mode); ``fn`` runs on frame 0 alone and its [N, C, h, w] map is turned into the others."""
    if isinstance(maps[0], tuple):
        if maps[0][0] is None:  # no view of the batch needs Eq. 3's maps
            return maps[0]
        return fn(*(m[0] for m in maps)), maps[0][1]
    n, frames = maps[0].shape[:2]
    if first_frame_turned:
        first = fn(*(m[:, 0] for m in maps))
        return torch.stack([rotate(first, -2 * math.pi * f / frames) for f in range(frames)], dim=1)
    out = fn(*(m.flatten(0, 1) for m in maps))
    return out.view(n, frames, *out.shape[1:])


def next_goal_window(todo, current, goal, occupied_goal, crop: int, num_rotations: int):
    """The cell of ``todo`` [B, h, w] (bool) most surrounded by others (an object's inside, where its
    window holds it all) and its goal window, cut to the goal's occupied cells, matched back
    (``match_back``) against ``current``: row, col [B] (0 where nothing is to do), active [B] bool
    (something is), match [B, h, w]."""
    width = current.shape[-1]
    inside = F.avg_pool2d(todo.float().unsqueeze(1), 3, stride=1, padding=1)[:, 0] * todo
    first = inside.flatten(1).argmax(dim=1)
    row, col = first // width, first % width
    masks = sample_patches(occupied_goal.float().unsqueeze(1), row.float(), col.float(), crop, [0.0])[:, 0]
    match = match_back(goal, current, row.float(), col.float(), (masks > 0.5).float(), num_rotations)
    return row, col, todo.flatten(1).any(dim=1), match


STANDING_RADIUS = 2  # cells: windows this close to a goal window's cell are the object standing there
TIE = 1e-6  # matches this close to the best are as good


def any_rival(current, goal, occupied_now, occupied_goal, crop: int, num_rotations: int, candidates: int):
    """A rival rule (``RIVAL_RULES["anyone"]``): a goal window at cell (row, col) [B] may be contested
    by every object in view more than half a template from it. Returns ``(row, col, match) -> [B, h, w]
    bool``, the rivals' cells (``match``, the window's [B, h, w], is not needed here)."""
    size = current.shape[-2:]
    return lambda row, col, match: occupied_now & ~square_around(row, col, crop // 2, size)


def preferring_rivals(current, goal, occupied_now, occupied_goal, crop: int, num_rotations: int, candidates: int):
    """A rival rule (``RIVAL_RULES["preferring"]``): of ``any_rival``'s cells, those where the window
    matches at least as well as every other goal window does within ``STANDING_RADIUS`` cells (where
    an object's best cells for two windows may lie). Returns ``(row, col, match) -> [B, h, w] bool``
    as ``any_rival`` does.

    An object that another goal shows better is that goal's, not this one's: without the rule, a
    placed object whose pose is a little off (a PLACE turns by whole steps of 2 pi / R) is contested
    by any object of its colour and height that matches its window better than it does, such as one
    lying far from its own free goal, and it is lifted again and again. The other goal windows are
    those of every goal cell (``goal_windows`` of the occupied goal cells, whether someone stands on
    them or not; matched back once, when first asked) more than half a template from the asked
    window's cell. A limit: the square does not stop at an object's edge, so an object placed within
    ``STANDING_RADIUS`` cells of a real owner lends the owner its own goal's match and can hide a
    blocker (a smaller square, or one that spreads through occupied cells alone, misses the other
    window's best cell on the rival in the case the rule is for; docs/ablations.md).
    """
    half = crop // 2
    elsewhere = any_rival(current, goal, occupied_now, occupied_goal, crop, num_rotations, candidates)
    windows = []

    def rival_cells(row, col, match):
        if not windows:
            windows.extend(goal_windows(occupied_goal, current, goal, occupied_goal, crop, num_rotations, candidates))
        best_other = match.new_full(match.shape, -1.0)
        for other_row, other_col, active, other in windows:
            apart = active & (torch.maximum((other_row - row).abs(), (other_col - col).abs()) > half)
            best_other = torch.where(apart.view(-1, 1, 1), torch.maximum(best_other, other), best_other)
        near = 2 * STANDING_RADIUS + 1
        best_other = F.max_pool2d(best_other.unsqueeze(1), near, stride=1, padding=STANDING_RADIUS)[:, 0]
        return elsewhere(row, col, match) & (match >= best_other)

    return rival_cells


def blocking_cells(
    current,
    goal,
    occupied_now,
    occupied_goal,
    crop: int,
    num_rotations: int,
    margin: float,
    candidates: int,
    rivals=any_rival,
) -> torch.Tensor:
    """Cells of objects standing where the goal shows another object in view better: [B, h, w] bool.

    In turn, up to ``candidates`` times, the first cell occupied now and in the goal that no earlier
    turn covered (the one most surrounded by others, an object's inside): its goal window (cut to the
    goal's occupied cells, ``match_back``) against the current view, on the object there (windows
    within ``STANDING_RADIUS`` cells, as a placed object may be off its goal by that much) and on its
    rivals (``rivals``, a rule of ``RIVAL_RULES``: by default ``any_rival``, every object more than half
    a template away). Contested: the occupied cells within half a template are a blocker's. Either way
    those cells are covered.
    """
    views = (current, goal, occupied_now, occupied_goal, crop, num_rotations)
    return contested_cells(*views, margin, candidates, rivals)[0]


def contested_cells(
    current, goal, occupied_now, occupied_goal, crop, num_rotations, margin, candidates, rivals=any_rival
):
    """``blocking_cells``' blockers [B, h, w] bool and, on each covered object's cells, how well the
    goal window under it matches it (its ``standing`` match; -1 where none was computed) [B, h, w]."""
    half = crop // 2
    views = (current, goal, occupied_now, occupied_goal, crop, num_rotations)
    rival_cells = rivals(*views, candidates)
    todo = occupied_now & occupied_goal
    blockers = torch.zeros_like(todo)
    standing_matches = torch.full(todo.shape, -1.0, device=current.device)
    for _ in range(candidates):
        if not bool(todo.any()):
            break
        row, col, active, match = next_goal_window(todo, current, goal, occupied_goal, crop, num_rotations)
        region = square_around(row, col, half, current.shape[-2:]) & occupied_now
        standing = region_best(match, square_around(row, col, STANDING_RADIUS, current.shape[-2:]))
        other = region_best(match, rival_cells(row, col, match))
        contested = active & (other > standing + margin)
        blockers |= contested.view(-1, 1, 1) & region
        covered = active.view(-1, 1, 1) & region
        standing_matches = torch.where(covered, standing.view(-1, 1, 1), standing_matches)
        todo &= ~covered
    return blockers, standing_matches


def free_goal_claimants(
    current,
    goal,
    occupied_now,
    occupied_goal,
    crop: int,
    num_rotations: int,
    margin: float,
    candidates: int,
    standing_matches: torch.Tensor | None = None,
) -> torch.Tensor:
    """Cells of objects standing on a goal that a free goal shows better than any object off the goals
    and than the goal under them: [B, h, w] bool.

    ``blocking_cells`` asks, of a goal window with an object on it, whether another object matches it
    better; an object placed on a look-alike's goal there is aligned with that window (it was placed
    to match it) and the owner, turned anywhere, may not be. This asks the other way round, of a goal
    window that nobody stands on (occupied in the goal, not now): in turn, up to ``candidates`` times,
    the first such cell no earlier turn covered (the one most surrounded by others), its goal window
    matched back (``match_back``) against the current view. If an object standing on goal cells
    matches it better, by more than ``margin``, than every object off the goal cells, that object's
    goal is this free one and it is a blocker where it stands. Not an object within
    ``STANDING_RADIUS`` cells of the free window's cell: that is its owner, a little off its goal;
    and not one that matches the free window no better than the goal window under it
    (``standing_matches``, ``contested_cells``' map: computed here if not given), as an object at
    its own goal does.
    """
    width = current.shape[-1]
    half = crop // 2
    on_goals, off_goals = occupied_now & occupied_goal, occupied_now & ~occupied_goal
    claimants = torch.zeros_like(on_goals)
    if not bool(on_goals.any()):  # nobody stands on a goal (as at an episode's start): no claimant
        return claimants
    views = (current, goal, occupied_now, occupied_goal, crop, num_rotations)
    standing_matches = _standing_matches(standing_matches, views, margin, candidates)
    for active, match, near in free_goal_windows(*views, candidates):
        eligible = on_goals & ~near & (match > standing_matches)  # the home check
        claiming = torch.where(eligible, match, match.new_tensor(-1.0)).flatten(1)
        best_standing, best_cell = claiming.amax(dim=1), claiming.argmax(dim=1)
        owner_nearby = region_best(match, near & occupied_now)
        off = region_best(match, off_goals & ~near)
        claimed = active & (best_standing > torch.maximum(off, owner_nearby) + margin)
        claim_row, claim_col = best_cell // width, best_cell % width
        claimants |= claimed.view(-1, 1, 1) & square_around(claim_row, claim_col, half, current.shape[-2:]) & on_goals
    return claimants


def goal_windows(todo, current, goal, occupied_goal, crop: int, num_rotations: int, candidates: int):
    """The goal windows of the cells of ``todo`` [B, h, w] (bool) in turn: up to ``candidates`` times, the
    first cell of ``todo`` that no earlier turn covered (``next_goal_window``), its goal window matched
    back against the current view. Yields row, col [B], active [B] bool (a window was left) and match
    [B, h, w]; the cells of the goal within half a template of it are covered for the next turn."""
    size, half = current.shape[-2:], crop // 2
    todo = todo.clone()
    for _ in range(candidates):
        if not bool(todo.any()):
            return
        row, col, active, match = next_goal_window(todo, current, goal, occupied_goal, crop, num_rotations)
        yield row, col, active, match
        todo &= ~(active.view(-1, 1, 1) & square_around(row, col, half, size) & occupied_goal)


def free_goal_windows(current, goal, occupied_now, occupied_goal, crop: int, num_rotations: int, candidates: int):
    """The free goal windows in turn, as the claim rules ask them (``goal_windows`` of the cells occupied
    in the goal and not now). Yields active [B] bool (a window was left), match [B, h, w] and the cells
    within ``STANDING_RADIUS`` of the window's cell [B, h, w] bool (its owner, a little off)."""
    free = occupied_goal & ~occupied_now
    for row, col, active, match in goal_windows(free, current, goal, occupied_goal, crop, num_rotations, candidates):
        yield active, match, square_around(row, col, STANDING_RADIUS, current.shape[-2:])


def _standing_matches(standing_matches, views, margin: float, candidates: int) -> torch.Tensor:
    """``standing_matches`` as given, else ``contested_cells``' map of them on ``views``."""
    return standing_matches if standing_matches is not None else contested_cells(*views, margin, candidates)[1]


def free_goal_owners(
    current,
    goal,
    occupied_now,
    occupied_goal,
    crop: int,
    num_rotations: int,
    margin: float,
    candidates: int,
    standing_matches: torch.Tensor | None = None,
) -> torch.Tensor:
    """Cells of the object, wherever it stands, that a free goal shows better than every other: [B, h, w] bool.

    ``free_goal_claimants`` looks for a free goal's object among those standing on goal cells only,
    leaving the others to Eq. 3, under which the goal shows bare table. But Eq. 3 matches within a
    window of cells: an object beside a look-alike's goal, or across its edge, looks placed, and its
    best-matching cells are off the goal cells, where ``free_goal_claimants`` does not look. Here, in
    turn, up to ``candidates`` times, the first free goal cell no earlier turn covered (the one most
    surrounded by others) has its goal window matched back (``match_back``) against the current view;
    its claimant is the best-matching cell beyond ``STANDING_RADIUS`` of it (not its owner, a little off)
    that passes the home check where it stands on goal cells (it matches the free window better than
    the goal window under it does, ``standing_matches``). Claimed when it leads, by more than ``margin``, every cell
    more than half a template from it (another object) and the owner nearby: the occupied cells
    within half a template of it that pass the home check too are a blocker's (not a placed
    neighbour's).
    """
    half = crop // 2
    claimants = torch.zeros_like(occupied_now)
    views = (current, goal, occupied_now, occupied_goal, crop, num_rotations)
    standing_matches = _standing_matches(standing_matches, views, margin, candidates)
    for active, match, near in free_goal_windows(*views, candidates):
        # the home check, on goal cells only: ``contested_cells`` also writes a placed object's standing
        # match on the off-goal cells within half a template of it, a neighbour's cells among them
        eligible = occupied_now & ~near & (~occupied_goal | (match > standing_matches))
        claiming = torch.where(eligible, match, match.new_tensor(-1.0))
        best = claiming.flatten(1).amax(dim=1).view(-1, 1, 1)
        # every best cell (cells can tie: a turned view would break the tie elsewhere) against the
        # objects beyond half a template of it; a tie between two objects is no lead
        best_elsewhere = best_beyond(torch.where(occupied_now & ~near, match, match.new_tensor(-1.0)), half)
        owner_nearby = region_best(match, near & occupied_now).view(-1, 1, 1)
        leads = (claiming >= best - TIE) & (best > torch.maximum(best_elsewhere, owner_nearby) + margin)
        its_cells = F.max_pool2d(leads.float().unsqueeze(1), 2 * half + 1, stride=1, padding=half)[:, 0] > 0
        claimants |= active.view(-1, 1, 1) & its_cells & eligible
    return claimants


def best_beyond(values: torch.Tensor, radius: int) -> torch.Tensor:
    """At each cell, the largest of ``values`` [B, h, w] over the cells more than ``radius`` away from
    it (Chebyshev): [B, h, w], -1 where there are none. The cells beyond a square are the rows above
    and below it and the columns left and right of it: running maxima of the rows' and columns' best."""
    rows, cols = values.amax(dim=2), values.amax(dim=1)  # [B, h], [B, w]

    def beyond(line: torch.Tensor) -> torch.Tensor:  # [B, n] -> [B, n]: the best more than radius before or after
        n = line.shape[1]
        floor = line.new_full((line.shape[0], radius + 1), -1.0)
        before = torch.cat([floor, line.cummax(dim=1).values], dim=1)[:, :n]
        after = torch.cat([line.flip(1).cummax(dim=1).values.flip(1), floor], dim=1)[:, radius + 1 :]
        return torch.maximum(before, after)

    return torch.maximum(beyond(rows)[:, :, None], beyond(cols)[:, None, :])


CLAIM_RULES = {"standing": free_goal_claimants, "anywhere": free_goal_owners}
"""``Eq3Config.claimants`` -> which objects a free goal may claim (``UncontestedSimilarity``'s ``claims``)."""

RIVAL_RULES = {"anyone": any_rival, "preferring": preferring_rivals}
"""``Eq3Config.rivals`` -> which objects may contest a goal window (``UncontestedSimilarity``'s ``rivals``)."""


def _best(eq4) -> BestMatch:
    return BestMatch()


def _uncontested(eq4) -> UncontestedMatch:
    return UncontestedMatch(eq4.own_goal_candidates, eq4.own_goal_margin)


OWN_GOAL_PARTS = {"best": _best, "uncontested": _uncontested}
"""``Eq4Config.own_goal`` -> the builder ``(eq4 config) -> part`` (``rearrange.modules.config.OWN_GOALS``)."""

"""The correlation terms of the paper, Eq. 3 (GRASP) and Eq. 4 (PLACE), as plain tensor functions.

The paper writes both as "cross-correlations" without fixing their shapes. What is computed here:

Both similarities are cosines of *centred* features by default (``centre``: each map minus its
per-channel spatial mean, as template matching's zero-mean normalised cross-correlation). Trunk
features are post-ReLU, hence non-negative, and the raw cosine between any two cells is high (about
0.8 between the table and an object with random-init trunks); the table covers most of the map, so
removing the mean removes its response and leaves what differs from the background: with untrained
trunks the raw cosine's PLACE argmax does not find the held object's goal, the centred one often does.

Eq. 3, ``grasp_correlation_subtraction``: phi_grasp is the current features scaled by a per-location
similarity to the goal, s(p) = max over a window W x W of offsets u of relu(cos(phi_t(p), phi_g(p+u)))
in [0, 1] (cosine of the centred features). The camera is fixed, so an object at its goal gives matching features at the same cell;
the window max tolerates offsets up to W // 2 cells (one 32-pixel cell is 6.4 cm at 2 mm/pixel, about
the 5 cm completion radius). phi' = phi_t - s * phi_t = (1 - s) phi_t: where the scene already looks
like the goal, the GRASP head sees weakened features and, for a head that is increasing in its
(non-negative) input features, a lower Q.

Eq. 4, ``place_value_map``: Q_place = similarity - depth occupancy, per rotation k (a yaw change):
* similarity (``template_similarity``): normalised cross-correlation (cosine) between a C x c x c
  feature template, cropped around the grasp pixel of the pre-grasp features and rotated by theta_k,
  and each c x c window of the goal features: [-1, 1], high where the goal shows the held object with
  that yaw change;
* depth occupancy (``depth_occupancy_correlation``): cross-correlation of the held object's footprint
  (pre-grasp depth above ``occupancy_height`` inside the crop window, rotated by theta_k) with a
  *forbidden* map, divided by the footprint's area: the fraction of the object that would land on a
  forbidden cell, in [0, 1]. Forbidden = occupied now (the held object is in the gripper, out of
  view, so this is the other objects) OR occupied in the goal AND not the held object's own goal.
  The held object's own goal is where the template matches best: ``own_goal_footprint`` stamps the
  footprint there (softly: a sharp softmax over (k, p) of the similarity, which has no ties to break
  and keeps the rotation equivariance exact), and that part of the goal occupancy is forgiven.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

_EPS = 1e-6


def _unit(features: torch.Tensor) -> torch.Tensor:
    """Channel-normalised features; zero vectors stay zero (and their gradient finite)."""
    return features / features.pow(2).sum(dim=1, keepdim=True).add(_EPS**2).sqrt()


def centre(features: torch.Tensor) -> torch.Tensor:
    """Each channel minus its spatial mean: [..., C, h, w] -> [..., C, h, w] (module doc: why).

    A 1 x 1 map centres to zeros (it has no background to remove): centred correlations need feature
    maps of at least 2 x 2 cells, e.g. 64 px heightmaps at stride 32.
    """
    return features - features.mean(dim=(-2, -1), keepdim=True)


def raw(features: torch.Tensor) -> torch.Tensor:
    """The features as they are (``centred=False``: the raw post-ReLU cosine)."""
    return features


FEATURE_NORMALISATIONS = {True: centre, False: raw}
"""``QNetConfig.centre_correlations`` -> what the similarities compare: ``centre``-d or ``raw`` maps."""


def goal_similarity(current: torch.Tensor, goal: torch.Tensor, window: int = 3, centred: bool = True) -> torch.Tensor:
    """s(p) = max_{|u|_inf <= window // 2} relu(cos(current[:, :, p], goal[:, :, p + u])).

    Shapes: current, goal [N, C, h, w] -> [N, 1, h, w] in [0, 1]. Outside the map counts as zero
    features (similarity 0). ``centred``: the cosine is of ``centre``-d maps.
    """
    if current.shape != goal.shape:
        raise ValueError(f"current {tuple(current.shape)} and goal {tuple(goal.shape)} features differ in shape")
    if centred:
        current, goal = centre(current), centre(goal)
    radius = window // 2
    cur, tgt = _unit(current), F.pad(_unit(goal), (radius,) * 4)
    height, width = current.shape[-2:]
    best = None
    # a loop over the W*W offsets keeps memory at one [N, 1, h, w] map (unfold would copy C*W*W)
    for dy in range(window):
        for dx in range(window):
            cos = (cur * tgt[..., dy : dy + height, dx : dx + width]).sum(dim=1, keepdim=True)
            best = cos if best is None else torch.maximum(best, cos)
    return best.clamp_min(0.0)


def grasp_correlation_subtraction(
    current: torch.Tensor,
    goal: torch.Tensor,
    window: int = 3,
    centred: bool = True,
    similarity_inputs: tuple[torch.Tensor, torch.Tensor] | None = None,
    gate_inputs: tuple[torch.Tensor, torch.Tensor] | None = None,
    blockers: torch.Tensor | None = None,
) -> torch.Tensor:
    """Eq. 3: phi'(o_t) = phi(o_t) - phi_grasp with phi_grasp = s * phi(o_t), s = ``goal_similarity``.

    Shapes: current phi(o_t), goal phi(o_g) [N, C, h, w] -> phi'(o_t) [N, C, h, w]. Where current and
    goal agree within ``window`` cells (an object at its goal) the features shrink towards 0; where
    the goal shows something else they are unchanged (s = 0 for orthogonal or opposite features).
    ``similarity_inputs``: (current, goal) maps [N, C', h, w] to compute s from instead of phi (e.g.
    the pooled heightmaps, ``Eq3Config.similarity="pixels"``); phi is still what
    is subtracted from. ``gate_inputs``: a second (current, goal) pair whose uncentred similarity
    multiplies s (``feature_sources.HeightProfiles``: the layout of heights around an object).
    ``blockers``: a map [N, 1, h, w] in [0, 1], 1 on objects that only look placed (they stand on a
    look-alike's goal, ``own_goals.UncontestedSimilarity``): s is 0 there. (Zero outside the map, so
    that a map turned with zero padding leaves the corners as they were.)
    """
    sim_current, sim_goal = similarity_inputs if similarity_inputs is not None else (current, goal)
    s = goal_similarity(sim_current, sim_goal, window, centred)
    if gate_inputs is not None:
        s = s * goal_similarity(*gate_inputs, window, centred=False)
    if blockers is not None:
        s = s * (1.0 - blockers)
    return current - s * current


def template_similarity(templates: torch.Tensor, goal: torch.Tensor, masks: torch.Tensor | None = None) -> torch.Tensor:
    """Normalised cross-correlation of each template with every window of the goal features.

    ``out[n, k, p] = <T_nk, G_n[p]>_M / (|T_nk|_M |G_n[p]|_M)`` where G_n[p] is the c x c window of
    goal features centred at cell p (zeros outside) and ``<a, b>_M = sum_u M_nk(u) <a(u), b(u)>``
    weighs each template cell by its mask (``masks`` None: all ones, the plain cosine). A mask that
    keeps only the held object's cells compares the object alone, not the neighbours that share its
    crop window (``lifted_mask``). Shapes: templates [N, K, C, c, c] (c odd), goal [N, C, h, w],
    masks [N, K, c, c] in [0, 1] -> [N, K, h, w] in [-1, 1].
    """
    n, k, channels, size, _ = templates.shape
    height, width = goal.shape[-2:]
    weighted = templates if masks is None else templates * masks[:, :, None]
    dots = F.conv2d(
        goal.reshape(1, n * channels, height, width),
        weighted.reshape(n * k, channels, size, size),
        padding=size // 2,
        groups=n,
    ).view(n, k, height, width)
    template_norm = (weighted * templates).flatten(2).sum(-1).add(_EPS**2).sqrt()  # [N, K]
    goal_energy = goal.pow(2).sum(dim=1, keepdim=True)  # [N, 1, h, w]
    if masks is None:  # one all-ones window for every template
        window_energy = F.conv2d(goal_energy, goal.new_ones(1, 1, size, size), padding=size // 2)
    else:
        window_energy = F.conv2d(
            goal_energy.reshape(1, n, height, width), masks.reshape(n * k, 1, size, size), padding=size // 2, groups=n
        ).view(n, k, height, width)
    window_norm = window_energy.clamp_min(0.0).add(_EPS**2).sqrt()
    return dots / (template_norm[..., None, None] * window_norm)


def outlined_template(templates: torch.Tensor, masks: torch.Tensor, background: torch.Tensor):
    """A lifted template with a one-cell ring of bare table around the object, so that it matches shapes.

    A template weighed by the lifted cells alone (``lifted_mask``) compares only where the object is:
    a larger object of the same colour covers those cells too and matches as well as the object's own
    goal. The ring (cells next to the object that the grasp did not lift) asks for the table there;
    it is filled with ``background`` rather than what stood beside the object before the grasp.
    Shapes: templates [N, K, C, c, c], masks [N, K, c, c] in [0, 1], background [N, K, C] -> the
    templates and masks to give ``template_similarity``, same shapes. A cell's new mask is the max
    of the mask over its 3 x 3 neighbourhood; the template is blended towards the background by the
    share of that weight the ring added.
    """
    grown = F.max_pool2d(masks, kernel_size=3, stride=1, padding=1)  # [N, K, c, c], >= masks
    ring_share = ((grown - masks) / grown.clamp_min(_EPS)).unsqueeze(2)  # 0 where grown is 0
    return templates * (1 - ring_share) + background[..., None, None] * ring_share, grown


def lifted_mask(grasp_depth: torch.Tensor, depth: torch.Tensor, height_threshold: float) -> torch.Tensor:
    """Where the GRASP emptied the table: the pre-grasp depth heightmap above the current one.

    The arm rests out of the camera's view between primitives, so after a successful GRASP these are
    the held object's pixels as the camera saw them leave (no segmentation: two heightmaps of the
    observation stream). [N, 1, H, W] x 2 metres -> [N, 1, H, W] in {0, 1}.
    """
    return (grasp_depth - depth > height_threshold).to(depth.dtype)


def occupancy_grid(depth: torch.Tensor, height_threshold: float, stride: int) -> torch.Tensor:
    """[N, 1, H, W] metres -> [N, 1, ceil(H/s), ceil(W/s)] float: 1 where any pixel of the cell is higher."""
    tallest = F.max_pool2d(depth, kernel_size=stride, stride=stride, ceil_mode=True)
    return (tallest > height_threshold).to(depth.dtype)


def depth_occupancy_correlation(
    footprints: torch.Tensor, forbidden: torch.Tensor, outside: float = 0.0
) -> torch.Tensor:
    """Eq. 4's depth term: the fraction of each footprint that lands on forbidden cells when centred at p.

    ``out[n, k, p] = sum_u M_nk(u) forbidden_n(p + u) / sum_u M_nk(u)`` (0 for an empty footprint).
    Shapes: footprints [N, K, m, m] (m odd) in [0, 1], forbidden [N, 1, ho, wo] -> [N, K, ho, wo].
    ``outside``: the forbidden value of cells beyond the map (0: free; 1: forbidden, so that a
    placement hanging over the edge of the workspace, out of the camera's view, is penalised for the
    part that hangs over).
    """
    n, k, size, _ = footprints.shape
    height, width = forbidden.shape[-2:]
    padded = F.pad(forbidden.reshape(1, n, height, width), (size // 2,) * 4, value=float(outside))
    overlap = F.conv2d(padded, footprints.reshape(n * k, 1, size, size), groups=n).view(n, k, height, width)
    area = footprints.flatten(2).sum(-1).clamp_min(_EPS)
    return overlap / area[..., None, None]


def own_goal_footprint(
    similarity: torch.Tensor, footprints: torch.Tensor, temperature: float, dilation: int
) -> torch.Tensor:
    """Where the held object itself belongs: its footprint stamped at the template's best match.

    ``w = softmax over (k, p) of similarity / temperature`` and ``out(q) = sum_{k,p} w_k(p) M_k(q - p)``,
    grown by ``dilation`` cells (max-pool). Shapes: similarity [N, K, ho, wo] on the occupancy grid,
    footprints [N, K, m, m] -> [N, 1, ho, wo] in [0, 1].
    """
    n, k, height, width = similarity.shape
    size = footprints.shape[-1]
    weights = torch.softmax(similarity.reshape(n, -1) / temperature, dim=1).view(1, n * k, height, width)
    stamp = F.conv_transpose2d(weights, footprints.reshape(n * k, 1, size, size), padding=size // 2, groups=n)
    stamp = stamp.view(n, 1, height, width)
    if dilation:
        stamp = F.max_pool2d(stamp, 2 * dilation + 1, stride=1, padding=dilation)
    return stamp.clamp(0.0, 1.0)


def forbidden_cells(
    current_occupancy: torch.Tensor, goal_occupancy: torch.Tensor, own_goal: torch.Tensor
) -> torch.Tensor:
    """Cells a placement must avoid: occupied now, or reserved by another object's goal.

    All [N, 1, ho, wo] in [0, 1]: max(current, goal * (1 - own_goal)).
    """
    return torch.maximum(current_occupancy, goal_occupancy * (1.0 - own_goal))


def place_value_map(
    similarity: torch.Tensor, depth_occupancy: torch.Tensor | None, occupancy_weight: float = 1.0
) -> torch.Tensor:
    """Eq. 4: phi_place = phi_similarity - w * phi_depth (``depth_occupancy`` None: the ablation without it).

    The paper's ``w`` is 1. A larger ``occupancy_weight`` lets a look-alike's template match no longer
    outweigh landing on an object that is there now, or on another object's goal (this project's
    lever, ``Eq4Config.occupancy_weight``). Shapes: both [N, R, H, W] -> [N, R, H, W].
    """
    if depth_occupancy is None:
        return similarity
    return similarity - occupancy_weight * depth_occupancy

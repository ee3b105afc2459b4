"""Eq. 3 and Eq. 4 on constructed feature maps and depths, at function and at head level."""

import pytest
import torch

from rearrange.modules import (
    GraspHead,
    PlaceHead,
    depth_occupancy_correlation,
    goal_similarity,
    grasp_correlation_subtraction,
    outlined_template,
    place_value_map,
    template_similarity,
)
from rearrange.modules.config import PLACE_TEMPLATES, QNetConfig
from rearrange.modules.place_templates import PLACE_TEMPLATE_PARTS, LiftedTemplate, WindowTemplate

E = torch.eye(4)


def eq3_scene(goal_offset=(0, 0)):
    """Object A (feature e0) at its goal (2, 2) [+ offset]; object B (e1) at (5, 5), its goal at (1, 6)."""
    current, goal = torch.zeros(1, 4, 8, 8), torch.zeros(1, 4, 8, 8)
    current[0, :, 2, 2] = E[0]
    goal[0, :, 2 + goal_offset[0], 2 + goal_offset[1]] = E[0]
    current[0, :, 5, 5] = E[1]
    goal[0, :, 1, 6] = E[1]
    return current, goal


def test_eq3_similarity_is_one_at_an_object_at_its_goal_and_tolerates_small_offsets():
    current, goal = eq3_scene()
    s = goal_similarity(current, goal, window=3, centred=False)  # exact zeros: the raw cosine
    assert s.shape == (1, 1, 8, 8)
    assert abs(s[0, 0, 2, 2].item() - 1.0) < 1e-5
    assert s[0, 0, 5, 5] == 0.0  # B is not where its goal is
    assert s.sum() - s[0, 0, 2, 2] == 0.0  # nothing else is similar
    one_cell_off = eq3_scene(goal_offset=(0, 1))
    assert goal_similarity(*one_cell_off, window=3, centred=False)[0, 0, 2, 2] > 0.99  # inside the window
    assert goal_similarity(*one_cell_off, window=1, centred=False)[0, 0, 2, 2] == 0.0  # no tolerance
    assert goal_similarity(*eq3_scene(goal_offset=(0, 2)), window=3, centred=False)[0, 0, 2, 2] == 0.0


def test_eq3_subtraction_removes_only_the_matched_features():
    current, goal = eq3_scene()
    shrunk = grasp_correlation_subtraction(current, goal, window=3, centred=False)
    assert shrunk[0, :, 2, 2].abs().max() < 1e-5
    untouched = torch.ones(8, 8, dtype=torch.bool)
    untouched[2, 2] = False
    assert torch.equal(shrunk[..., untouched], current[..., untouched])


def test_eq3_centring_ignores_the_shared_table_response():
    """Post-ReLU features share a positive table response; raw cosines then see every object in the table."""
    table = torch.tensor([0.0, 0.0, 1.0, 1.0])
    a, b = torch.tensor([1.0, 0.0, 0.5, 0.5]), torch.tensor([0.0, 1.0, 0.5, 0.5])
    current, goal = table.view(1, 4, 1, 1).repeat(1, 1, 8, 8), table.view(1, 4, 1, 1).repeat(1, 1, 8, 8)
    current[0, :, 2, 2], goal[0, :, 2, 2] = a, a  # A at its goal
    current[0, :, 5, 5], goal[0, :, 1, 6] = b, b  # B away from its goal: the goal shows table at (5, 5)
    raw = goal_similarity(current, goal, window=3, centred=False)[0, 0]
    centred = goal_similarity(current, goal, window=3)[0, 0]
    assert raw[5, 5] > 0.5  # B looks "in place" to the raw cosine
    assert centred[5, 5] < 0.05
    assert centred[2, 2] > 0.99


def monotone_grasp_head():
    """A GRASP head whose Q increases with every (non-negative) feature: BN identity, positive convs."""
    head = GraspHead(4, hidden=3, kernel_size=1, grasp_correlation=True).eval()
    with torch.no_grad():
        for conv in (head.fcn[2], head.fcn[5]):
            conv.weight.uniform_(0.2, 1.0)
    return head


def test_eq3_lowers_grasp_q_at_the_object_at_its_goal_and_nowhere_else():
    current, goal = eq3_scene()
    head = monotone_grasp_head()
    with torch.no_grad():
        q_on = head(current, goal, output_size=(64, 64))[0, 0]  # 8 pixels per feature cell
        head.grasp_correlation = False
        q_off = head(current, goal, output_size=(64, 64))[0, 0]
    assert q_on[19, 19] < q_off[19, 19] - 0.1  # the centre of object A, cell (2, 2)
    assert q_on[43, 43] == q_off[43, 43] > 0  # object B, which is not at its goal
    # bilinear upsampling spreads cell (2, 2) over pixels 12..27; beyond one cell nothing changes
    changed = (q_on != q_off).nonzero()
    assert changed.numel() and changed.min() >= 12 and changed.max() <= 27


# ---- Eq. 4 ----------------------------------------------------------------------------------------
# 80 x 80 heightmap, 16 x 16 feature cells of 5 pixels; cell u is centred at pixel 5u + 2.
SIZE, CELLS = 80, 16


def cell_box(depth, cells, height=0.03):
    for row, col in cells:
        depth[..., 5 * row : 5 * row + 5, 5 * col : 5 * col + 5] = height


def eq4_scene(goal_spot_taken: bool):
    """The held object spans cells (4,4)=e0 and (4,5)=e1 before the grasp (grasped at (4,4)).

    Its goal is at (10,10)=e0, (11,10)=e1: turned by +90 degrees, so PLACE rotation k = 1 of R = 4.
    Another object belongs at (3,12) (e2) and now stands at (12,3), or on the held object's goal spot.
    (12,12) shows a partial match (e0 alone, no object there: free).
    """
    grasp_features = torch.zeros(1, 4, CELLS, CELLS)
    grasp_features[0, :, 4, 4], grasp_features[0, :, 4, 5] = E[0], E[1]
    goal_features = torch.zeros(1, 4, CELLS, CELLS)
    goal_features[0, :, 10, 10], goal_features[0, :, 11, 10] = E[0], E[1]
    goal_features[0, :, 3, 12] = E[2]
    goal_features[0, :, 12, 12] = E[0]
    grasp_depth, goal_depth, depth = (torch.zeros(1, 1, SIZE, SIZE) for _ in range(3))
    cell_box(grasp_depth, [(4, 4), (4, 5)])
    cell_box(goal_depth, [(10, 10), (11, 10), (3, 12)])
    cell_box(depth, [(10, 10), (11, 10)] if goal_spot_taken else [(12, 3)])
    grasp_pixel = torch.tensor([[0, 22, 22]])  # centre of cell (4, 4)
    return grasp_features, goal_features, grasp_pixel, depth, goal_depth, grasp_depth


def best_place(head, scene):
    with torch.no_grad():
        q = head(*scene)[0]  # [R, H, W]
    k, row, col = (int(i) for i in torch.unravel_index(q.argmax(), q.shape))
    return k, row, col, q


def test_eq4_template_similarity_finds_the_turned_object():
    grasp_features, goal_features = eq4_scene(False)[:2]
    template = grasp_features[:, :, 3:6, 3:6].unsqueeze(1)  # [1, 1, C, 3, 3] around (4, 4)
    turned = torch.rot90(template, -1, dims=(-2, -1))  # content +90 degrees (rotations.rotate's rule)
    sim = template_similarity(torch.cat([template, turned], 1), goal_features)
    assert sim.shape == (1, 2, CELLS, CELLS)
    assert abs(sim[0, 1, 10, 10].item() - 1.0) < 1e-5 and sim[0, 0, 10, 10] < 0.8
    assert abs(sim[0, 1, 12, 12].item() - 2**-0.5) < 1e-5  # e0 alone: cosine 1/sqrt(2)


def test_eq4_depth_term_is_the_overlap_fraction_and_subtracts():
    footprint = torch.ones(1, 1, 3, 3)
    forbidden = torch.zeros(1, 1, 5, 5)
    forbidden[0, 0, 2, 2] = 1.0
    overlap = depth_occupancy_correlation(footprint, forbidden)
    assert abs(overlap[0, 0, 2, 3].item() - 1 / 9) < 1e-6 and overlap[0, 0, 0, 0] == 0.0
    similarity = torch.ones(1, 1, 5, 5)
    assert place_value_map(similarity, overlap)[0, 0, 2, 2] == 1 - 1 / 9
    # with the cells beyond the map forbidden, a corner placement hangs 5 of its 9 cells over the edge
    outside = depth_occupancy_correlation(footprint, forbidden, outside=1.0)
    assert abs(outside[0, 0, 0, 0].item() - 5 / 9) < 1e-6 and abs(outside[0, 0, 0, 2].item() - 3 / 9) < 1e-6
    assert torch.equal(outside[..., 1:4, 1:4], overlap[..., 1:4, 1:4])  # inside, nothing changes
    assert torch.equal(place_value_map(similarity, None), similarity)
    # a weight of 3: a cell with a third of the footprint on a forbidden cell ties with nothing at all
    third = torch.full((1, 1, 1, 1), 1 / 3)
    assert place_value_map(torch.ones(1, 1, 1, 1), third, occupancy_weight=3.0).item() == pytest.approx(0.0)
    assert place_value_map(torch.ones(1, 1, 1, 1), third).item() == pytest.approx(2 / 3)  # the paper's weight


def test_the_place_head_weighs_its_occupancy_term():
    scene = eq4_scene(goal_spot_taken=True)
    paper, heavy = (PlaceHead(4, crop_cells=3, occupancy_stride=1, occupancy_weight=w) for w in (1.0, 3.0))
    alone = PlaceHead(4, crop_cells=3, occupancy_stride=1, place_depth_correlation=False)
    with torch.no_grad():
        q_paper, q_heavy, similarity = paper(*scene), heavy(*scene), alone(*scene)
    # Q = similarity - w * occupancy (scale 1, bias 0 as built): the heavy head subtracts it three times
    assert torch.allclose(q_heavy - similarity, 3 * (q_paper - similarity), atol=1e-5)
    assert (q_paper < similarity - 0.1).any()  # the occupied spot is in view: the term is not zero
    with pytest.raises(ValueError, match="eq4.occupancy_weight=0"):  # checked once, by the config
        QNetConfig(eq4=dict(occupancy_weight=0))


def test_the_template_parts_are_the_configs_template_names():
    assert tuple(PLACE_TEMPLATE_PARTS) == PLACE_TEMPLATES
    assert all(part.name == name for name, part in PLACE_TEMPLATE_PARTS.items())
    assert isinstance(PlaceHead(4).template, WindowTemplate)  # the paper's Eq. 4 by default


def test_eq4_best_match_wins_when_free_and_its_own_goal_is_not_penalised():
    head = PlaceHead(num_rotations=4, crop_cells=3, occupancy_stride=1)
    scene = eq4_scene(goal_spot_taken=False)
    k, row, col, q_on = best_place(head, scene)
    assert k == 1 and abs(row - 52) <= 2 and abs(col - 52) <= 2  # cell (10, 10), turned 90 degrees
    head.place_depth_correlation = False
    k_off, row_off, col_off, q_off = best_place(head, scene)
    assert (k_off, abs(row_off - 52) <= 2, abs(col_off - 52) <= 2) == (1, True, True)
    # the goal depth shows an object at (10, 10), but it is the held one's own goal: barely lowered
    assert q_off[1, 52, 52] - q_on[1, 52, 52] < 0.05
    # another object's goal, (3, 12), is forbidden
    assert q_off[:, 17, 62].max() - q_on[:, 17, 62].max() > 0.3


def test_eq4_occupied_best_match_moves_the_argmax_off_it():
    head = PlaceHead(num_rotations=4, crop_cells=3, occupancy_stride=1)
    scene = eq4_scene(goal_spot_taken=True)
    head.place_depth_correlation = False
    k, row, col, _ = best_place(head, scene)
    assert k == 1 and abs(row - 52) <= 2 and abs(col - 52) <= 2  # without the depth term: collides
    head.place_depth_correlation = True
    k, row, col, q = best_place(head, scene)
    assert max(abs(row - 52), abs(col - 52)) > 7  # off the occupied spot (the footprint reaches 7 px)
    assert abs(row - 62) <= 2 and abs(col - 62) <= 2  # to the free partial match at (12, 12)


def test_eq4_masked_similarity_with_a_full_mask_is_the_plain_cosine():
    torch.manual_seed(0)
    templates, goal = torch.randn(2, 3, 4, 5, 5), torch.randn(2, 4, 9, 9)
    plain = template_similarity(templates, goal)
    assert torch.allclose(template_similarity(templates, goal, torch.ones(2, 3, 5, 5)), plain, atol=1e-5)


def test_eq4_masked_template_is_not_lured_by_the_neighbour_it_was_grasped_beside():
    """The held bar (1, 1) beside a neighbour (-1) in its 3 x 3 crop; in the goal, the bar alone at
    (2, 2) and a look-alike bar (1, 0.6) beside the neighbour at (7, 7). By hand: the whole window's
    cosine is 2 / sqrt(6) = 0.816 at the goal and 2.6 / (sqrt(3) sqrt(2.36)) = 0.977 at the decoy;
    the held cells' alone, 1.0 and 1.6 / (sqrt(2) sqrt(1.36)) = 0.970."""
    template = torch.zeros(1, 1, 1, 3, 3)
    template[..., 1, :] = torch.tensor([-1.0, 1.0, 1.0])
    goal = torch.zeros(1, 1, 11, 11)
    goal[0, 0, 2, 2:4] = 1.0
    goal[0, 0, 7, 6:9] = torch.tensor([-1.0, 1.0, 0.6])
    held = torch.zeros(1, 1, 3, 3)
    held[0, 0, 1, 1:] = 1.0
    window, lifted = template_similarity(template, goal)[0, 0], template_similarity(template, goal, held)[0, 0]
    assert abs(window[2, 2].item() - 0.816) < 1e-3 and abs(window[7, 7].item() - 0.977) < 1e-3
    assert abs(lifted[2, 2].item() - 1.0) < 1e-4 and abs(lifted[7, 7].item() - 0.970) < 1e-3
    assert divmod(int(window.argmax()), 11) == (7, 7) and divmod(int(lifted.argmax()), 11) == (2, 2)


def test_eq4_lifted_template_sees_only_what_the_grasp_lifted():
    """A neighbour in the crop window, standing before and after the grasp, changes the window
    template's PLACE map but not the lifted one's (raw cosines, no depth term: centring and
    occupancy would see the neighbour anywhere in the map)."""
    scene = list(eq4_scene(goal_spot_taken=False))
    with_neighbour = [t.clone() for t in scene]
    with_neighbour[0][0, :, 4, 3] = E[3]  # the neighbour's features, one cell left of the held object
    for depth_index in (3, 5):  # there now and before the grasp: not lifted
        cell_box(with_neighbour[depth_index], [(4, 3)], height=0.05)
    maps = {}
    for template in ("window", "lifted"):
        head = PlaceHead(
            4, crop_cells=3, place_depth_correlation=False, centred=False, template=PLACE_TEMPLATE_PARTS[template]()
        )
        with torch.no_grad():
            maps[template] = (head(*scene), head(*with_neighbour))
    window_change = (maps["window"][0] - maps["window"][1]).abs().max()
    lifted_change = (maps["lifted"][0] - maps["lifted"][1]).abs().max()
    assert window_change > 0.1 and lifted_change < 1e-5
    assert best_place(PlaceHead(4, crop_cells=3, template=LiftedTemplate()), scene)[:1] == (1,)  # still the turned goal


def test_eq4_lifted_template_with_nothing_lifted_is_the_window_template():
    """A grasp the camera did not see lift anything (the pre-grasp depth nowhere above the current
    one): the lifted template falls back to the whole window, for the similarity and the footprint."""
    scene = list(eq4_scene(goal_spot_taken=False))
    scene[3] = scene[5].clone()  # the current depth equals the pre-grasp depth
    with torch.no_grad():
        window = PlaceHead(4, crop_cells=3)(*scene)
        lifted = PlaceHead(4, crop_cells=3, template=LiftedTemplate())(*scene)
    assert torch.allclose(window, lifted, atol=1e-5)


def test_eq4_outlined_template_tells_the_object_from_a_larger_lookalike():
    """One held cell (e0); in the goal, its own goal (one e0 cell) and a 3 x 3 block of e0 (a larger
    object of the same colour). The lifted cell alone matches both with cosine 1; with a ring of
    table (zero features) around it, the block's window has energy 9 and the cosine is 1 / 3."""
    template = torch.zeros(1, 1, 4, 3, 3)
    template[0, 0, :, 1, 1] = E[0]
    template[0, 0, :, 1, 0] = E[3]  # a neighbour beside it before the grasp: the ring replaces it
    mask = torch.zeros(1, 1, 3, 3)
    mask[0, 0, 1, 1] = 1.0
    goal = torch.zeros(1, 4, 12, 12)
    goal[0, :, 2, 2] = E[0]
    goal[0, :, 7:10, 7:10] = E[0][:, None, None]
    outlined, ring_mask = outlined_template(template, mask, torch.zeros(1, 1, 4))
    assert torch.equal(ring_mask, torch.ones(1, 1, 3, 3)) and outlined[0, 0, 3, 1, 0] == 0.0
    lifted = template_similarity(template, goal, mask)[0, 0]
    ringed = template_similarity(outlined, goal, ring_mask)[0, 0]
    assert abs(lifted[2, 2].item() - 1.0) < 1e-5 and abs(lifted[8, 8].item() - 1.0) < 1e-5
    assert abs(ringed[2, 2].item() - 1.0) < 1e-5 and abs(ringed[8, 8].item() - 1 / 3) < 1e-4


def test_eq4_outlined_head_places_on_the_own_goal_not_on_a_larger_lookalike():
    """PlaceHead end to end (pixel depths, the lifted mask from them, the table from the median cell):
    the held one-cell object's goal at (10, 10); a 3 x 3 block of the same features centred at (3, 11)."""
    grasp_features = torch.zeros(1, 4, CELLS, CELLS)
    grasp_features[0, :, 4, 4] = E[0]
    goal_features = torch.zeros(1, 4, CELLS, CELLS)
    goal_features[0, :, 10, 10] = E[0]
    goal_features[0, :, 2:5, 10:13] = E[0][:, None, None]
    grasp_depth, goal_depth, depth = (torch.zeros(1, 1, SIZE, SIZE) for _ in range(3))
    cell_box(grasp_depth, [(4, 4)])
    scene = (grasp_features, goal_features, torch.tensor([[0, 22, 22]]), depth, goal_depth, grasp_depth)
    at = {"own": (52, 52), "block": (17, 57)}  # pixel centres of cells (10, 10) and (3, 11)
    for template, block_value in (("lifted", 1.0), ("outlined", 1 / 3)):
        head = PlaceHead(
            4, crop_cells=3, place_depth_correlation=False, centred=False, template=PLACE_TEMPLATE_PARTS[template]()
        )
        k, row, col, q = best_place(head, scene)
        assert abs(q[0][at["own"]].item() - 1.0) < 1e-4
        assert abs(q[0][at["block"]].item() - block_value) < 1e-3, template
    assert max(abs(row - 52), abs(col - 52)) <= 2  # the outlined head's best PLACE: the own goal


def test_eq4_sub_rotations_match_a_goal_between_two_orientations():
    """A 3-cell bar (e0) held; its goal is the bar turned by 45 degrees, half way between two of R = 4
    orientations, and one cell of e0 lies elsewhere (a smaller object's goal; cosine 1 / sqrt(3) with
    the bar). With one turn per orientation the turned goal matches worse than the small object; with 3
    sub-rotations (template turns of -30, 0 and +30 degrees around each orientation) it matches
    better than the small object, which a turned (bilinearly blurred) template also matches better
    than before. One sub-rotation is the paper's head."""
    grasp_features, goal_features = torch.zeros(1, 4, CELLS, CELLS), torch.zeros(1, 4, CELLS, CELLS)
    for col in (3, 4, 5):
        grasp_features[0, :, 4, col] = E[0]
    for step in (-1, 0, 1):
        goal_features[0, :, 10 + step, 10 + step] = E[0]  # the held bar's own goal, turned 45 degrees
    goal_features[0, :, 3, 11] = E[0]  # a one-cell object
    grasp_depth, goal_depth, depth = (torch.zeros(1, 1, SIZE, SIZE) for _ in range(3))
    cell_box(grasp_depth, [(4, 3), (4, 4), (4, 5)])
    scene = (grasp_features, goal_features, torch.tensor([[0, 22, 22]]), depth, goal_depth, grasp_depth)
    own, small = (52, 52), (17, 57)  # pixel centres of cells (10, 10) and (3, 11)

    def best_at(sub_rotations):
        head = PlaceHead(4, crop_cells=3, place_depth_correlation=False, centred=False, sub_rotations=sub_rotations)
        with torch.no_grad():
            q = head(*scene)[0].amax(0)  # the best orientation at each pixel
        return q[own].item(), q[small].item(), q

    own_1, small_1, paper = best_at(1)
    own_3, small_3, _ = best_at(3)
    with torch.no_grad():
        assert torch.equal(
            paper, PlaceHead(4, crop_cells=3, place_depth_correlation=False, centred=False)(*scene)[0].amax(0)
        )
    assert abs(small_1 - 3**-0.5) < 1e-4 and own_1 < small_1  # one turn per orientation: the other goal
    assert own_3 > small_3 > small_1  # sub-rotations: the own goal

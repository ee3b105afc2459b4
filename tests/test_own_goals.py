"""Eq. 4's own-goal parts (rearrange.modules.own_goals) on a constructed one-colour scene."""

import functools

import pytest
import torch

from rearrange.modules import PlaceHead
from rearrange.modules.backbones import PixelFeatures
from rearrange.modules.config import OWN_GOALS, RIVALS, QNetConfig
from rearrange.modules.goal_inputs import SubtractGoalMatch
from rearrange.modules.own_goals import (
    CLAIM_RULES,
    OWN_GOAL_PARTS,
    RIVAL_RULES,
    BestMatch,
    UncontestedMatch,
    UncontestedSimilarity,
    best_beyond,
    blocking_cells,
    free_goal_claimants,
    free_goal_owners,
)
from rearrange.modules.place_templates import LiftedTemplate

SIZE, CELLS = 80, 16  # 5 heightmap pixels per feature cell
E = torch.eye(4)
HELD_GOAL, OTHER_GOAL = [(10, 10)], [(3, 10), (3, 11)]


def put(depth, cells, height=0.03):
    for row, col in cells:
        depth[..., 5 * row : 5 * row + 5, 5 * col : 5 * col + 5] = height


def centre_pixel(cell):
    return 5 * cell[0] + 2, 5 * cell[1] + 2


def look_alike_scene():
    """Every object one colour (feature e0). The held object is one cell, grasped at (4, 4); another
    object, two cells, stands at (12, 3)-(12, 4) and belongs at (3, 10)-(3, 11). The held object's goal
    (10, 10) looks a little off (0.9 e0 + 0.1 e3, as a turned view would), so its template matches
    each cell of the other object's goal better (cosine 1) than its own (0.994)."""
    grasp_features, goal_features = torch.zeros(1, 4, CELLS, CELLS), torch.zeros(1, 4, CELLS, CELLS)
    grasp_depth, depth, goal_depth = (torch.zeros(1, 1, SIZE, SIZE) for _ in range(3))
    other_now = [(12, 3), (12, 4)]
    for row, col in [(4, 4), *other_now]:
        grasp_features[0, :, row, col] = E[0]
    for row, col in OTHER_GOAL:
        goal_features[0, :, row, col] = E[0]
    goal_features[0, :, 10, 10] = 0.9 * E[0] + 0.1 * E[3]
    put(grasp_depth, [(4, 4), *other_now])
    put(depth, other_now)  # the held object is in the gripper, out of view
    put(goal_depth, HELD_GOAL + OTHER_GOAL)
    return grasp_features, goal_features, torch.tensor([[0, 22, 22]]), depth, goal_depth, grasp_depth


def place_values(own_goal):
    head = PlaceHead(4, crop_cells=3, centred=False, template=LiftedTemplate(), own_goal=own_goal)
    with torch.no_grad():
        return head(*look_alike_scene())[0].amax(0)  # best orientation per pixel


def best_cell(own_goal):
    q = place_values(own_goal)
    row, col = (int(i) for i in torch.unravel_index(q.argmax(), q.shape))
    return row // 5, col // 5


def test_the_best_match_forgives_a_look_alikes_goal_and_places_there():
    assert best_cell(BestMatch()) in OTHER_GOAL


def test_an_uncontested_own_goal_leaves_the_look_alikes_goal_to_it():
    """Matched back against the pre-grasp view, the other goal's window (one cell and its ring, where
    the other object's second cell shows) matches the two-cell object (1.0) better than the held one
    (0.71): it is the other's, stays forbidden, and the held object's own goal is forgiven instead."""
    assert best_cell(UncontestedMatch(candidates=4, margin=0.05)) == HELD_GOAL[0]
    held_goal = centre_pixel(HELD_GOAL[0])
    forgiven = place_values(UncontestedMatch(candidates=4, margin=0.05))[held_goal].item()
    assert abs(forgiven - 0.994) < 0.01  # the template match, nothing subtracted
    # with one candidate only, the other's goal is contested and nothing is forgiven: the held
    # object's goal counts as another's, and its occupancy is subtracted
    assert place_values(UncontestedMatch(candidates=1, margin=0.05))[held_goal].item() < forgiven - 0.3
    # a margin above the contest's (0.29) lets the look-alike's goal pass as the held object's own
    assert best_cell(UncontestedMatch(candidates=4, margin=0.5)) in OTHER_GOAL


def test_the_own_goal_is_a_validated_config_value():
    assert set(OWN_GOAL_PARTS) == set(OWN_GOALS)
    config = QNetConfig(eq4={"own_goal": "uncontested", "own_goal_candidates": 2, "own_goal_margin": 0.1})
    part = OWN_GOAL_PARTS[config.eq4.own_goal](config.eq4)
    assert isinstance(part, UncontestedMatch) and (part.candidates, part.margin) == (2, 0.1)
    for bad in ({"own_goal": "nearest"}, {"own_goal_candidates": 0}, {"own_goal_margin": -0.1}):
        with pytest.raises(ValueError, match="own_goal"):
            QNetConfig(eq4=bad)


def test_eq3_blockers_are_a_validated_config_value():
    pixels = {"features": "pixels"}
    assert QNetConfig(eq3={"similarity": "pixel_heights", "uncontested": True}, eq4=pixels).eq3.uncontested
    with pytest.raises(ValueError, match="'shared'"):  # no maps of its own to add the blockers to
        QNetConfig(eq3={"uncontested": True}, eq4=pixels)
    with pytest.raises(ValueError, match="eq4.features='pixels'"):  # the match-back reads Eq. 4's pooled heightmaps
        QNetConfig(eq3={"similarity": "pixels", "uncontested": True}, eq4={"features": "shared"})
    for bad in ({"uncontested": "yes"}, {"uncontested_margin": -1.0}):
        with pytest.raises(ValueError, match="eq3.uncontested"):
            QNetConfig(eq3={"similarity": "pixels", **bad}, eq4=pixels)


def blocker_scene():
    """One colour (e0) on 16 x 16 cells. An L of three cells belongs at (3, 10)-(3, 11)-(4, 10) and
    stands at (12, 3)-(13, 3)-(12, 2), turned by 90 degrees; a one-cell object stands on the L's goal at
    (3, 10), its own goal (10, 10) empty; another one-cell object stands at its goal (8, 3)."""
    current, goal = torch.zeros(1, 4, CELLS, CELLS), torch.zeros(1, 4, CELLS, CELLS)
    now, then = [(12, 3), (13, 3), (12, 2), (3, 10), (8, 3)], [(3, 10), (3, 11), (4, 10), (10, 10), (8, 3)]
    for cells, maps in ((now, current), (then, goal)):
        for row, col in cells:
            maps[0, :, row, col] = E[0]
    occupied_now, occupied_goal = current[:, 0] > 0, goal[:, 0] > 0
    return current, goal, occupied_now, occupied_goal


def test_an_object_on_a_look_alikes_goal_is_a_blocker_and_a_placed_one_is_not():
    """The goal window at (3, 10) shows the L: matched back, the L in view matches it in full (1.0),
    the one-cell object standing there at 0.58. The one-cell object at its own goal matches its goal
    window as well as the other one-cell object does (a tie, within the margin): placed."""
    blockers = blocking_cells(*blocker_scene(), crop=3, num_rotations=4, margin=0.05, candidates=4)
    assert blockers[0, 3, 10]
    assert blockers.sum() == 1  # nothing else: not the L, not the placed object
    # the margin decides: above the contest's 0.42 the blocker passes for placed
    assert not blocking_cells(*blocker_scene(), crop=3, num_rotations=4, margin=0.5, candidates=4).any()


def claimant_scene():
    """One colour (e0) on 16 x 16 cells. A bar of three cells belongs at (3, 8)-(3, 9)-(3, 10) and stands
    diagonally at (10, 2)-(11, 3)-(12, 4), a turn none of the 4 orientations matches; a bar of two
    cells stands on its goal at (3, 8)-(3, 9), its own goal (7, 12)-(8, 12) (upright) free; a
    one-cell object stands at its goal (13, 12)."""
    current, goal = torch.zeros(1, 4, CELLS, CELLS), torch.zeros(1, 4, CELLS, CELLS)
    now = [(10, 2), (11, 3), (12, 4), (3, 8), (3, 9), (13, 12)]
    then = [(3, 8), (3, 9), (3, 10), (7, 12), (8, 12), (13, 12)]
    for cells, maps in ((now, current), (then, goal)):
        for row, col in cells:
            maps[0, :, row, col] = E[0]
    return current, goal, current[:, 0] > 0, goal[:, 0] > 0


def test_an_object_that_a_free_goal_shows_is_a_blocker_where_the_owner_is_turned():
    """The three-cell goal window matched back: the two-cell bar standing on it matches it at 0.82, the
    diagonal owner at 0.58, so ``blocking_cells`` takes the bar for placed. The free upright goal
    matches the bar in full (1.0, turned by 90 degrees), better than the goal under it (0.82) and
    than the diagonal owner (0.5): the bar is a claimant. The free cell (3, 10) next to the bar is
    left to the bar (its owner, a cell off), not claimed for the one-cell object at its goal."""
    scene = claimant_scene()
    assert not blocking_cells(*scene, crop=5, num_rotations=4, margin=0.05, candidates=6).any()
    claimants = free_goal_claimants(*scene, crop=5, num_rotations=4, margin=0.05, candidates=6)
    assert claimants[0].nonzero().tolist() == [[3, 8], [3, 9]]
    # the margin decides: below the bar's lead over the owner (0.5) it is claimed, above not
    assert free_goal_claimants(*scene, crop=5, num_rotations=4, margin=0.45, candidates=6).any()
    assert not free_goal_claimants(*scene, crop=5, num_rotations=4, margin=0.55, candidates=6).any()


def test_blockers_and_claims_turn_with_the_view():
    """What ``eq3.blocker_frames="first"`` relies on (``own_goals._per_view``): on a view turned by
    quarter turns, the blockers and the claims are those of the view as it is, turned."""
    preferring = functools.partial(blocking_cells, rivals=RIVAL_RULES["preferring"])
    parts = ((blocking_cells, blocker_scene(), 3), (free_goal_claimants, claimant_scene(), 5))
    others = (
        (free_goal_owners, beside_scene(), 5),
        (free_goal_owners, claimant_scene(), 5),
        (preferring, two_contests_scene(), 5),
    )
    for part, scene, crop in (*parts, *others):
        settings = dict(crop=crop, num_rotations=4, margin=0.05, candidates=6)
        found = part(*scene, **settings)
        assert found.any()  # the comparison sees a blocker, a claim
        for turns in (1, 2, 3):
            turned = [torch.rot90(m, turns, dims=(-2, -1)) for m in scene]
            assert torch.equal(part(*turned, **settings), torch.rot90(found, turns, dims=(-2, -1)))


def test_blocker_frames_is_a_validated_config_value():
    eq3 = {"similarity": "pixel_heights", "uncontested": True}
    pixels = {"features": "pixels"}
    assert QNetConfig(eq3={**eq3, "blocker_frames": "first"}, eq4=pixels, mode="fast").eq3.blocker_frames == "first"
    with pytest.raises(ValueError, match="needs mode='fast'"):
        QNetConfig(eq3={**eq3, "blocker_frames": "first"}, eq4=pixels, mode="faithful")
    with pytest.raises(ValueError, match="eq3.blocker_frames"):
        QNetConfig(eq3={**eq3, "blocker_frames": "some"}, eq4=pixels, mode="fast")


def test_an_object_at_its_own_goal_is_not_claimed_by_a_look_alikes_free_goal():
    """A one-cell object at its goal (13, 12) and its look-alike's free goal (8, 12), seen a little
    off (0.9 e0 + 0.1 e3); the look-alike stands off the goals, seen differently (0.8 e0 + 0.6 e1).
    The free goal matches the placed object better (0.99) than its owner (0.79), but worse than the
    goal under it (1.0): not claimed. Without that comparison (no standing matches) it would be."""
    current, goal = torch.zeros(1, 4, CELLS, CELLS), torch.zeros(1, 4, CELLS, CELLS)
    current[0, :, 13, 12] = goal[0, :, 13, 12] = E[0]
    goal[0, :, 8, 12] = 0.9 * E[0] + 0.1 * E[3]
    current[0, :, 10, 3] = 0.8 * E[0] + 0.6 * E[1]
    scene = (current, goal, current.norm(dim=1) > 0, goal.norm(dim=1) > 0)
    settings = dict(crop=5, num_rotations=4, margin=0.05, candidates=6)
    assert not free_goal_claimants(*scene, **settings).any()
    unknown = torch.full((1, CELLS, CELLS), -1.0)
    assert free_goal_claimants(*scene, **settings, standing_matches=unknown)[0].nonzero().tolist() == [[13, 12]]


def test_free_goal_claims_are_a_validated_config_value_and_reach_eq3():
    pixels = {"features": "pixels"}
    config = QNetConfig(eq3={"similarity": "pixel_heights", "uncontested": True, "free_goal_claims": True}, eq4=pixels)
    assert config.eq3.free_goal_claims
    with pytest.raises(ValueError, match="needs eq3.uncontested=True"):
        QNetConfig(eq3={"similarity": "pixel_heights", "free_goal_claims": True}, eq4=pixels)
    with pytest.raises(ValueError, match="eq3.free_goal_claims='yes'"):
        QNetConfig(eq3={"similarity": "pixel_heights", "uncontested": True, "free_goal_claims": "yes"}, eq4=pixels)
    current, goal, occupied_now, occupied_goal = claimant_scene()
    blockers = {}
    for claims in (False, True):
        features = PixelFeatures(4, torch.device("cpu"))  # its stride: the tallest pixels, unused here
        rule = CLAIM_RULES[config.eq3.claimants] if claims else None
        similarity = UncontestedSimilarity(None, features, 0.0, 4, 5, centred=False, claims=rule)
        tallest = (occupied_now.float().unsqueeze(1), occupied_goal.float().unsqueeze(1))
        blockers[claims] = similarity.blockers(current[:, :1], current, goal, *tallest)
    assert not blockers[False].any() and blockers[True][0, 0, 3, 8] == blockers[True][0, 0, 3, 9] == 1.0


def beside_scene():
    """One colour (e0) on 16 x 16 cells. A bar of two cells belongs at (10, 11)-(10, 12) (free) and
    stands at (3, 4)-(3, 5), off every goal cell, beside the goal of a one-cell object that stands at
    it, (3, 7); a second one-cell object stands at its goal (12, 3)."""
    current, goal = torch.zeros(1, 4, CELLS, CELLS), torch.zeros(1, 4, CELLS, CELLS)
    now, then = [(3, 4), (3, 5), (3, 7), (12, 3)], [(10, 11), (10, 12), (3, 7), (12, 3)]
    for cells, maps in ((now, current), (then, goal)):
        for row, col in cells:
            maps[0, :, row, col] = E[0]
    return current, goal, current[:, 0] > 0, goal[:, 0] > 0


def test_a_free_goal_claims_its_object_beside_a_look_alikes_goal_only_with_the_anywhere_rule():
    """The bar stands on no goal cell: ``free_goal_claimants`` never looks at it. The free goal window
    matched back matches the bar in full (1.0) and each one-cell object at 0.71 (one of its two cells
    and the ring): ``free_goal_owners`` claims the bar's two cells, and not the placed one-cell object
    beside it (within half a template), which matches its own goal window better than the free one."""
    settings = dict(crop=5, num_rotations=4, margin=0.05, candidates=6)
    assert not free_goal_claimants(*beside_scene(), **settings).any()
    claimants = free_goal_owners(*beside_scene(), **settings)
    assert claimants[0].nonzero().tolist() == [[3, 4], [3, 5]]
    # the margin decides: below the bar's lead over the one-cell objects it is claimed, above not
    lead = 1.0 - 0.71
    assert free_goal_owners(*beside_scene(), **{**settings, "margin": lead - 0.05}).any()
    assert not free_goal_owners(*beside_scene(), **{**settings, "margin": lead + 0.05}).any()


def test_the_anywhere_rule_claims_an_object_seen_a_little_off_beside_a_placed_one():
    """The bar seen a little off (0.98 e0 + 0.2 e1, as a turned view would) matches its free goal
    below 1, less well than the placed one-cell object matches its own goal window: both of the bar's
    cells are still claimed (the home check asks it only of objects on goal cells)."""
    current, goal, occupied_now, occupied_goal = beside_scene()
    current[0, :, 3, 4] = current[0, :, 3, 5] = 0.98 * E[0] + 0.2 * E[1]
    settings = dict(crop=5, num_rotations=4, margin=0.05, candidates=6)
    claimants = free_goal_owners(current, goal, occupied_now, occupied_goal, **settings)
    assert claimants[0].nonzero().tolist() == [[3, 4], [3, 5]]


def test_the_anywhere_rule_claims_no_object_the_free_goal_shows_no_better_than_another():
    """Two bars alike, both off the goals: the free goal shows each as well (a tie): neither is claimed.
    And an object at its own goal is not claimed by a look-alike's free goal (the home check)."""
    current, goal, occupied_now, occupied_goal = beside_scene()
    current[0, :, 7, 1] = current[0, :, 7, 2] = E[0]  # a second bar, as the first
    settings = dict(crop=5, num_rotations=4, margin=0.05, candidates=6)
    assert not free_goal_owners(current, goal, current[:, 0] > 0, occupied_goal, **settings).any()
    current, goal = torch.zeros(1, 4, CELLS, CELLS), torch.zeros(1, 4, CELLS, CELLS)
    current[0, :, 13, 12] = goal[0, :, 13, 12] = E[0]
    goal[0, :, 8, 12] = 0.9 * E[0] + 0.1 * E[3]
    current[0, :, 10, 3] = 0.8 * E[0] + 0.6 * E[1]
    claimants = free_goal_owners(current, goal, current.norm(dim=1) > 0, goal.norm(dim=1) > 0, **settings)
    assert not claimants[0, 13, 12]


def test_best_beyond_is_the_best_value_more_than_a_radius_away():
    values = torch.rand(2, 7, 9, generator=torch.Generator().manual_seed(0)) * 2 - 1
    expected = torch.full_like(values, -1.0)
    for b, i, j in torch.cartesian_prod(torch.arange(2), torch.arange(7), torch.arange(9)).tolist():
        rows, cols = torch.meshgrid(torch.arange(7), torch.arange(9), indexing="ij")
        beyond = torch.maximum((rows - i).abs(), (cols - j).abs()) > 2
        expected[b, i, j] = values[b][beyond].max()
    torch.testing.assert_close(best_beyond(values, 2), expected)
    assert (best_beyond(values, 8) == -1).all()  # nothing is more than 8 cells away on 7 x 9


def test_claimants_is_a_validated_config_value():
    eq3 = {"similarity": "pixel_heights", "uncontested": True, "free_goal_claims": True}
    pixels = {"features": "pixels"}
    assert QNetConfig(eq3=eq3, eq4=pixels).eq3.claimants == "standing"
    assert QNetConfig(eq3={**eq3, "claimants": "anywhere"}, eq4=pixels).eq3.claimants == "anywhere"
    with pytest.raises(ValueError, match="eq3.claimants='everyone' is not supported"):
        QNetConfig(eq3={**eq3, "claimants": "everyone"}, eq4=pixels)
    with pytest.raises(ValueError, match="needs eq3.free_goal_claims=True"):
        QNetConfig(eq3={**eq3, "free_goal_claims": False, "claimants": "anywhere"}, eq4=pixels)


def off_pose_scene():
    """One colour (e0) on 16 x 16 cells. A two-cell bar stands at its goal (3, 4)-(3, 5), seen off its
    pose (0.6 e0 + 0.8 e1, as a PLACE turned by a whole step leaves it); a three-cell bar belongs at
    (7, 10)-(9, 10) (free, upright) and stands at (11, 2)-(11, 4)."""
    current, goal = torch.zeros(1, 4, CELLS, CELLS), torch.zeros(1, 4, CELLS, CELLS)
    for row, col in [(3, 4), (3, 5)]:
        goal[0, :, row, col] = E[0]
        current[0, :, row, col] = 0.6 * E[0] + 0.8 * E[1]
    for row, col in [(11, 2), (11, 3), (11, 4)]:
        current[0, :, row, col] = E[0]
    for row, col in [(7, 10), (8, 10), (9, 10)]:
        goal[0, :, row, col] = E[0]
    return current, goal, current.norm(dim=1) > 0, goal.norm(dim=1) > 0


def two_contests_scene():
    """``off_pose_scene`` and ``blocker_scene`` side by side on 32 x 32 cells (the second one 16 cells
    down and right): a placed bar off its pose and a real blocker."""
    current, goal = torch.zeros(1, 4, 32, 32), torch.zeros(1, 4, 32, 32)
    for (now, then, *_), corner in ((off_pose_scene(), 0), (blocker_scene(), 16)):
        current[..., corner : corner + CELLS, corner : corner + CELLS] = now
        goal[..., corner : corner + CELLS, corner : corner + CELLS] = then
    return current, goal, current.norm(dim=1) > 0, goal.norm(dim=1) > 0


def test_a_placed_object_off_its_pose_is_contested_only_by_a_rival_no_other_goal_shows_better():
    """The placed bar's goal window matches it at 0.6 and the three-cell bar at 0.82: any rival
    contests it (a blocker, lifted again). The three-cell bar's own free goal shows it in full (1.0),
    so with the ``preferring`` rule it is that goal's and contests nothing. A real blocker stays one:
    the L's goal window shows the L better than any other goal does."""
    settings = dict(crop=5, num_rotations=4, margin=0.05, candidates=8)
    bar, blocker = [[3, 4], [3, 5]], [[16 + 3, 16 + 10]]
    assert blocking_cells(*two_contests_scene(), **settings)[0].nonzero().tolist() == bar + blocker
    preferring = blocking_cells(*two_contests_scene(), **settings, rivals=RIVAL_RULES["preferring"])
    assert preferring[0].nonzero().tolist() == blocker
    # a batch of scenes is each scene on its own
    scenes = [two_contests_scene(), off_pose_scene(), blocker_scene()]
    scenes[1:] = [[torch.nn.functional.pad(m, (0, 16, 0, 16)) for m in scene] for scene in scenes[1:]]
    batch = [torch.cat(maps) for maps in zip(*scenes)]
    alone = torch.cat([blocking_cells(*scene, **settings, rivals=RIVAL_RULES["preferring"]) for scene in scenes])
    assert alone.flatten(1).any(1).tolist() == [True, False, True]  # the bar alone has none, under this rule
    assert torch.equal(blocking_cells(*batch, **settings, rivals=RIVAL_RULES["preferring"]), alone)


def test_rivals_is_a_validated_config_value_and_reaches_the_blockers():
    eq3 = {"similarity": "pixel_heights", "uncontested": True}
    pixels = {"features": "pixels"}
    assert set(RIVAL_RULES) == set(RIVALS)
    assert QNetConfig(eq3=eq3, eq4=pixels).eq3.rivals == "anyone"
    config = QNetConfig(eq3={**eq3, "rivals": "preferring"}, eq4=pixels)
    with pytest.raises(ValueError, match="eq3.rivals='some' is not supported"):
        QNetConfig(eq3={**eq3, "rivals": "some"}, eq4=pixels)
    with pytest.raises(ValueError, match="needs eq3.uncontested=True"):
        QNetConfig(eq3={"similarity": "pixel_heights", "rivals": "preferring"}, eq4=pixels)
    current, goal, occupied_now, occupied_goal = off_pose_scene()
    tallest = (occupied_now.float().unsqueeze(1), occupied_goal.float().unsqueeze(1))
    blockers = {}
    for rivals in ("anyone", config.eq3.rivals):
        features = PixelFeatures(4, torch.device("cpu"))  # its stride: the tallest pixels, unused here
        rule = RIVAL_RULES[rivals]
        similarity = UncontestedSimilarity(None, features, 0.0, 4, 5, centred=False, rivals=rule)
        blockers[rivals] = similarity.blockers(current[:, :1], current, goal, *tallest)
    assert blockers["anyone"][0, 0, 3, 4] == 1.0 and not blockers["preferring"].any()


def test_eq3_keeps_the_features_of_a_blocker():
    """Eq. 3 weakens an object that looks like the goal where it stands: with the map of blockers, the
    blocker's features pass unchanged and a placed object's are still removed."""
    current, goal, *occupied = blocker_scene()
    blockers = blocking_cells(current, goal, *occupied, crop=3, num_rotations=4, margin=0.05, candidates=4)
    match = SubtractGoalMatch(window=1, centred=False)
    plain = match(current, goal, current, goal)
    kept = match(current, goal, current, goal, blockers.float().unsqueeze(1))
    assert plain[0, 0, 3, 10] == 0.0 and kept[0, 0, 3, 10] == 1.0  # the blocker
    assert plain[0, 0, 8, 3] == 0.0 and kept[0, 0, 8, 3] == 0.0  # the placed object


def test_the_uncontested_own_goal_without_evidence_is_a_clear_error():
    similarity, footprints = torch.zeros(1, 4, 8, 8), torch.ones(1, 4, 3, 3)
    assert BestMatch()(similarity, footprints, None)[1].all()  # the best match needs nothing else
    with pytest.raises(ValueError, match="give evidence"):
        UncontestedMatch()(similarity, footprints, None)

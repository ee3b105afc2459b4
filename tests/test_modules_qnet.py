"""The Q network as a TorchRL module: shapes, rotation semantics in both modes, goal cache, keys."""

import math

import pytest
import torch

from rearrange.modules import QNetConfig, RearrangeQNet
from rearrange.modules.config import Eq4Config
from rearrange.modules.rotations import rotate, rotate_points
from rearrange.testing import random_observation

SIZE = 64
MAPS = [
    "color_heightmap",
    "depth_heightmap",
    "goal_color_heightmap",
    "goal_depth_heightmap",
    "grasp_color_heightmap",
    "grasp_depth_heightmap",
]


def qnet(**overrides):
    torch.manual_seed(0)
    settings = dict(backbone="resnet18", num_rotations=4)
    settings.update(overrides)
    return RearrangeQNet(QNetConfig(**settings)).eval()


def observation(batch=2, seed=0, grasp_pixel=(40, 21)):
    td = random_observation(batch, SIZE, holding=True, generator=torch.Generator().manual_seed(seed))
    td["grasp_pixel"][..., 1], td["grasp_pixel"][..., 2] = grasp_pixel
    return td


def rotated(td, angle):
    """Every heightmap and grasp_pixel's (row, col) turned by ``angle`` about the workspace centre."""
    out = td.clone()
    for key in MAPS:
        out[key] = rotate(td[key], angle)
    pixel = td["grasp_pixel"].clone()
    rows, cols = rotate_points(pixel[..., 1], pixel[..., 2], angle, SIZE, SIZE)
    pixel[..., 1], pixel[..., 2] = rows.round().long(), cols.round().long()
    out["grasp_pixel"] = pixel
    return out


def expected_after_rotation(q, steps, angle):
    """DESIGN.md: PUSH/GRASP Q'[k] = rotated Q[k - m]; PLACE Q'[k] = rotated Q[k] (k is a yaw change)."""
    expected = torch.empty_like(q)
    num_rotations = q.shape[-3]
    for k in range(num_rotations):
        expected[:, :2, k] = rotate(q[:, :2, (k - steps) % num_rotations], angle)
        expected[:, 2, k] = rotate(q[:, 2, k], angle)
    return expected


def central_disc(fraction=0.35):
    coords = torch.arange(SIZE).float() - (SIZE - 1) / 2
    rows, cols = torch.meshgrid(coords, coords, indexing="ij")
    return rows**2 + cols**2 < (fraction * SIZE) ** 2


@pytest.mark.parametrize("mode", ["faithful", "fast"])
def test_output_layout_for_any_batch_shape(mode):
    net = qnet(mode=mode)
    for batch in ([2], [], [1, 2]):
        td = random_observation(batch, SIZE)
        with torch.no_grad():
            q = net(td)["action_value"]
        assert q.shape == (*batch, 3, 4, SIZE, SIZE) and q.dtype == torch.float32 and q.isfinite().all()


@pytest.mark.parametrize("mode", ["faithful", "fast"])
@pytest.mark.parametrize("num_rotations, steps", [(4, 1), (4, 2), (4, 3), (8, 2), (8, 6)])
def test_rotating_the_inputs_by_quarter_turns_permutes_rotations(mode, num_rotations, steps):
    net = qnet(mode=mode, num_rotations=num_rotations)
    angle = steps * 2 * math.pi / num_rotations  # 90, 180, 270 degrees
    td = observation()
    with torch.no_grad():
        q = net(td.clone())["action_value"]
        q_turned = net(rotated(td, angle))["action_value"]
    expected = expected_after_rotation(q, steps, angle)
    for primitive in range(3):
        scale = q[:, primitive].abs().max()
        error = (q_turned[:, primitive] - expected[:, primitive]).abs().max()
        assert error <= 1e-4 * scale, (primitive, error, scale)  # exact up to float rounding


def test_faithful_mode_permutes_rotations_at_45_degrees_within_interpolation():
    net = qnet(mode="faithful", num_rotations=8)
    angle = 2 * math.pi / 8
    td = observation(grasp_pixel=(31, 31))  # on the centre, a pixel that stays a pixel
    with torch.no_grad():
        q = net(td.clone())["action_value"]
        q_turned = net(rotated(td, angle))["action_value"]
    expected = expected_after_rotation(q, 1, angle)
    disc = central_disc()
    # random-init trunks on twice-interpolated inputs: agreement to ~10% (exact at 90 degrees, above)
    for primitive, tolerance in ((0, 0.15), (1, 0.15), (2, 0.2)):
        scale = q[:, primitive].abs().max()
        error = (q_turned[:, primitive] - expected[:, primitive])[..., disc].abs().max()
        assert error <= tolerance * scale, (primitive, error / scale)
    # and the permutation matters: without it the maps would not agree
    unpermuted = (q_turned[:, 0] - torch.stack([rotate(q[:, 0, k], angle) for k in range(8)], 1))[..., disc]
    assert unpermuted.abs().max() > 0.25 * q[:, 0].abs().max()


def test_faithful_and_fast_modes_score_the_same_directions():
    # R = 4 = F: both modes see the four quarter turns, faithful on a zero-padded canvas, fast on the
    # map itself. Where the trunks' receptive field stays inside the map (a central disc at stride 8
    # on 128 px) the local heads must agree for every rotation index k; Eq. 3 and Eq. 4 are left
    # out, because they centre over the whole map, padding included
    size = 128
    td = random_observation(1, size, generator=torch.Generator().manual_seed(0))
    settings = dict(num_rotations=4, head_kernel_size=1, feature_stride=8, eq3=dict(grasp=False))
    faithful, fast = qnet(mode="faithful", **settings), qnet(mode="fast", fast_frames=4, **settings)
    for name, value in faithful.state_dict().items():
        assert torch.equal(value, fast.state_dict()[name]), name  # the same weights
    with torch.no_grad():
        q_faithful = faithful(td.clone())["action_value"]
        q_fast = fast(td.clone())["action_value"]
    coords = torch.arange(size).float() - (size - 1) / 2
    disc = coords[:, None] ** 2 + coords[None, :] ** 2 < (0.1 * size) ** 2
    for primitive in (0, 1):  # PUSH, GRASP
        scale = q_faithful[:, primitive].abs().max()
        error = (q_faithful[:, primitive] - q_fast[:, primitive])[..., disc].abs().max()
        assert error <= 0.01 * scale, (primitive, error / scale)
        # rotation k of one mode is not rotation k + 1 of the other: the comparison can fail
        shifted = (q_faithful[:, primitive] - q_fast[:, primitive].roll(1, dims=1))[..., disc].abs().max()
        assert shifted > 0.2 * scale, (primitive, shifted / scale)


def test_goal_cache_reuses_features_only_while_valid():
    net = qnet(mode="fast")
    network = net.network
    td = observation()
    with torch.no_grad():
        first = net(td.clone())["action_value"]
        misses = network.goal_cache.misses
        again = net(td.clone())["action_value"]
        assert network.goal_cache.misses == misses and network.goal_cache.hits >= 2  # both samples
        torch.testing.assert_close(again, first)
        changed = td.clone()
        changed["goal_depth_heightmap"][1] += 0.01  # a new goal for sample 1 only
        cached = net(changed.clone())["action_value"]
        assert network.goal_cache.misses == misses + 1
        network.reset_goal_cache()
        fresh = net(changed.clone())["action_value"]
        torch.testing.assert_close(cached, fresh)
        assert not torch.allclose(cached[1], first[1])
        misses = network.goal_cache.misses
        next(network.features.parameters()).add_(0.01)  # new weights invalidate everything
        net(changed.clone())
        assert network.goal_cache.misses == misses + 2
    net.train()  # BatchNorm in training mode: the cache is bypassed
    misses = network.goal_cache.misses
    with torch.no_grad():
        net(changed.clone())
    assert network.goal_cache.misses == misses


def test_faithful_mode_never_caches():
    net = qnet(mode="faithful")
    with torch.no_grad():
        net(observation())
        net(observation())
    assert net.network.goal_cache.hits == 0 and net.network.goal_cache.misses == 0


def test_keys_can_be_renamed_and_switches_toggled():
    net = qnet(mode="fast")
    td = observation()
    td.rename_key_("color_heightmap", "rgb")
    net.set_keys(color="rgb", action_value="q")
    assert "rgb" in net.in_keys and net.out_keys == ["q"]
    with torch.no_grad():
        q_on = net(td.clone())["q"]
        with net.switched(grasp_correlation="off", place_depth_correlation=False):
            q_off = net(td.clone())["q"]
            assert net.config.eq3.grasp is False and net.network.place_head.place_depth_correlation is False
        assert net.grasp_correlation and net.place_depth_correlation  # restored after the block
        with pytest.raises(ValueError, match="eq3.grasp='sometimes' is not a switch"):  # the config's name
            net.set_switches(grasp_correlation="sometimes")
        assert net.grasp_correlation  # a bad value changes nothing
        with pytest.raises(AttributeError, match="grasp_correlation"):
            net.grasp_correlation = False  # read-only: set_switches or switched change it
        assert net.set_switches(grasp_correlation=False) is net and not net.grasp_correlation
    torch.testing.assert_close(q_on[:, 0], q_off[:, 0])  # PUSH does not use either
    assert not torch.allclose(q_on[:, 1], q_off[:, 1]) and not torch.allclose(q_on[:, 2], q_off[:, 2])
    with pytest.raises(ValueError, match=r"unknown input role\(s\) \['colour'\]"):
        net.set_keys(colour="x")


def test_the_occupancy_term_switches_off_and_back_with_its_weight():
    net = qnet(mode="fast", eq4=Eq4Config(occupancy_weight=2.0))
    td = observation()
    with torch.no_grad():
        q_on = net(td.clone())["action_value"]
        with net.switched(place_depth_correlation=False):  # a weight of an absent term is not refused here
            q_off = net(td.clone())["action_value"]
            assert net.config.eq4.occupancy is False and net.config.eq4.occupancy_weight == 1.0
        assert net.config.eq4.occupancy_weight == 2.0 and net.place_depth_correlation
        torch.testing.assert_close(net(td.clone())["action_value"], q_on)
    assert not torch.allclose(q_on[:, 2], q_off[:, 2])


def test_device_argument_places_every_parameter():
    net = RearrangeQNet(backbone="resnet18", num_rotations=4, device=torch.device("cpu"))
    assert {p.device.type for p in net.parameters()} == {"cpu"}
    with pytest.raises(ValueError, match="square with a side that is a multiple of 32"):
        net(random_observation(1, 48))


@pytest.mark.parametrize("mode", ["faithful", "fast"])
@pytest.mark.parametrize("place_features", ["frozen", "pixels"])
def test_own_place_features_keep_eq4_off_the_trained_trunks(mode, place_features):
    shared, own = qnet(mode=mode), qnet(mode=mode, eq4=dict(features=place_features))
    place_trunks = own.network.eq4_features.extractor
    assert shared.network.place_extractor is shared.network.features and own.network.place_extractor is place_trunks
    assert not shared.network.eq4_features.own_features and own.network.eq4_features.own_features
    assert not any(p.requires_grad for p in place_trunks.parameters())
    td = observation()
    with torch.no_grad():
        before = {"shared": shared(td.clone())["action_value"], "own": own(td.clone())["action_value"]}
        if place_features == "frozen":  # a copy of the trunks as built: identical until they train
            for name, value in own.network.features.state_dict().items():
                torch.testing.assert_close(place_trunks.state_dict()[name], value, msg=name)
            torch.testing.assert_close(before["own"], before["shared"])
        else:  # another feature map for Eq. 4 only
            torch.testing.assert_close(before["own"][:, :2], before["shared"][:, :2])
            assert not torch.allclose(before["own"][:, 2], before["shared"][:, 2])
        for net in (shared, own):  # "training" moves the shared trunks
            for p in net.network.features.parameters():
                p.add_(0.05 * torch.randn_like(p))
        after = {"shared": shared(td.clone())["action_value"], "own": own(td.clone())["action_value"]}
    torch.testing.assert_close(after["own"][:, 2], before["own"][:, 2])  # PLACE: Eq. 4 unchanged
    assert not torch.allclose(after["own"][:, :2], before["own"][:, :2])  # PUSH, GRASP follow the trunks
    assert not torch.allclose(after["shared"][:, 2], before["shared"][:, 2])


def test_pixel_features_are_the_normalised_heightmaps_averaged_over_cells():
    from rearrange.modules import PixelFeatures
    from rearrange.modules.backbones import DEPTH_MEAN_M, DEPTH_STD_M, IMAGENET_MEAN, IMAGENET_STD

    color, depth = torch.rand(2, 3, 32, 32), 0.05 * torch.rand(2, 1, 32, 32)
    features = PixelFeatures(stride=8)(color, depth)
    assert features.shape == (2, 4, 4, 4)
    cell = (slice(None), slice(8, 16), slice(16, 24))  # cell (row 1, col 2) of sample 1
    for c in range(3):
        expected = ((color[1, c][cell[1:]] - IMAGENET_MEAN[c]) / IMAGENET_STD[c]).mean()
        torch.testing.assert_close(features[1, c, 1, 2], expected)
    torch.testing.assert_close(features[1, 3, 1, 2], ((depth[1, 0][cell[1:]] - DEPTH_MEAN_M) / DEPTH_STD_M).mean())
    with pytest.raises(ValueError, match=r"stride=5 is not supported: allowed \[2, 4, 8, 16, 32\]"):
        PixelFeatures(stride=5)


def test_colour_kernels_tell_close_colours_apart_where_the_rgb_channels_do_not():
    """A purple and a magenta 0.22 apart in RGB (a look-alike pair of a failed episode), each a square
    on a grey table: the cosine of their centred cells (depth included) is above 0.9 in the
    normalised RGB channels and below 0.8 in the colour kernels, whose raw vectors' cosine is below
    0.35."""
    from rearrange.modules import PixelFeatures
    from rearrange.modules.backbones import colour_kernels
    from rearrange.modules.correlation import centre

    purple, magenta, grey = (0.65, 0.07, 0.74), (0.87, 0.01, 0.71), (0.5, 0.5, 0.5)
    color, depth = torch.tensor(grey).view(1, 3, 1, 1).repeat(1, 1, 32, 32), torch.zeros(1, 1, 32, 32)
    color[0, :, 0:8, 0:8] = torch.tensor(purple).view(3, 1, 1)
    color[0, :, 16:24, 16:24] = torch.tensor(magenta).view(3, 1, 1)
    depth[0, :, 0:8, 0:8] = depth[0, :, 16:24, 16:24] = 0.04

    def cosine(levels):
        cells = centre(PixelFeatures(stride=8, colour_levels=levels)(color, depth))[0]  # [C, 4, 4]
        a, b = cells[:, 0, 0], cells[:, 2, 2]
        return float(a @ b / (a.norm() * b.norm()))

    assert cosine(None) > 0.9 and cosine(6) < 0.8
    pair = colour_kernels(torch.tensor([purple, magenta]).view(2, 3, 1, 1), 6).flatten(1)
    assert float(pair[0] @ pair[1]) < 0.35
    kernels = colour_kernels(torch.rand(2, 3, 5, 5), 6)
    assert kernels.shape == (2, 216, 5, 5)
    torch.testing.assert_close(kernels.norm(dim=1), torch.ones(2, 5, 5))
    # PixelFeatures pools them without building the 216 channels per pixel: the same cells
    noise = torch.rand(2, 3, 16, 16)
    pooled = torch.nn.functional.avg_pool2d(colour_kernels(noise, 6), 4)
    torch.testing.assert_close(
        PixelFeatures(stride=4, colour_levels=6)(noise, torch.zeros(2, 1, 16, 16))[:, :216], pooled
    )
    assert PixelFeatures(stride=8, colour_levels=6)(color, depth).shape == (1, 217, 4, 4)
    with pytest.raises(ValueError, match=r"colour_levels=7 is not supported: allowed None or \[2, 3, 4, 5, 6\]"):
        PixelFeatures(stride=8, colour_levels=7)


def test_eq4_with_colour_kernels_prefers_the_own_goal_over_a_close_colour():
    """A held purple square; in the goal its own spot and a magenta square's spot, both free: the
    PLACE Q at the own goal exceeds the look-alike's by a wider margin with colour kernels."""
    td = observation(batch=1, grasp_pixel=(16, 16))
    grey, purple, magenta = (
        torch.tensor(c).view(3, 1, 1) for c in ((0.5, 0.5, 0.5), (0.65, 0.07, 0.74), (0.87, 0.01, 0.71))
    )
    for key in ("color_heightmap", "goal_color_heightmap", "grasp_color_heightmap"):
        td[key] = grey.expand(3, SIZE, SIZE).clone().expand_as(td[key]).clone()
    for key in ("depth_heightmap", "goal_depth_heightmap", "grasp_depth_heightmap"):
        td[key] = torch.zeros_like(td[key])
    td["grasp_color_heightmap"][..., :, 12:20, 12:20] = purple
    td["grasp_depth_heightmap"][..., :, 12:20, 12:20] = 0.04
    own, lookalike = (44, 20), (20, 44)  # centres of the two goal squares (8 x 8 pixels)
    for (r, c), colour in ((own, purple), (lookalike, magenta)):
        td["goal_color_heightmap"][..., :, r - 4 : r + 4, c - 4 : c + 4] = colour
        td["goal_depth_heightmap"][..., :, r - 4 : r + 4, c - 4 : c + 4] = 0.04
    margins = {}
    for levels in (None, 6):
        net = qnet(
            mode="fast",
            feature_stride=8,
            eq4=dict(features="pixels", pixel_stride=4, crop_cells=5, template="lifted", colour_levels=levels),
        )
        with torch.no_grad():
            place = net(td.clone())["action_value"].view(3, 4, SIZE, SIZE)[2].amax(0)
        margins[levels] = float(place[own] - place[lookalike])
    assert margins[6] > 0 and margins[6] > margins[None] + 0.1, margins


def test_frozen_place_trunks_are_cached_and_untouched_by_training():
    from rearrange.objectives import RearrangementLoss
    from rearrange.testing import random_transition

    net = qnet(mode="fast", eq4=dict(features="frozen"))
    network = net.network
    frozen_state = {k: v.clone() for k, v in network.eq4_features.extractor.state_dict().items()}
    td = random_transition(4, SIZE, 4, generator=torch.Generator().manual_seed(0))
    loss = RearrangementLoss(net)
    optimizer = torch.optim.Adam([p for p in net.parameters() if p.requires_grad], lr=1e-2)
    net.train()
    for _ in range(2):
        optimizer.zero_grad()
        loss(td.clone())["loss"].backward()
        optimizer.step()
    for name, value in network.eq4_features.extractor.state_dict().items():
        torch.testing.assert_close(value, frozen_state[name], msg=name)
    assert not network.eq4_features.extractor.color_trunk.training  # BatchNorm statistics stay too
    with torch.no_grad():  # a frozen trunk is deterministic: cached even while the net trains
        net(observation())
        misses = network.eq4_features.goal_cache.misses
        net(observation())
    assert network.eq4_features.goal_cache.misses == misses and network.eq4_features.goal_cache.hits >= 2


@pytest.mark.parametrize("mode", ["faithful", "fast"])
def test_push_correlation_makes_push_q_depend_on_the_goal(mode):
    """Eq. 3 before the PUSH head (eq3.push): a new goal changes PUSH Q; off (the paper's
    PUSH head), it cannot."""
    td = observation()
    other_goal = td.clone()
    other_goal["goal_color_heightmap"] = td["goal_color_heightmap"].flip(-1)
    other_goal["goal_depth_heightmap"] = td["goal_depth_heightmap"].flip(-1)
    for on in (False, True):
        net = qnet(mode=mode, eq3=dict(push=on), feature_stride=8)
        with torch.no_grad():
            push = net(td.clone())["action_value"][:, 0]
            push_other = net(other_goal.clone())["action_value"][:, 0]
        difference = (push - push_other).abs().max() / push.abs().max()
        if on:
            assert difference > 1e-3
        else:
            assert difference == 0


@pytest.mark.parametrize("mode", ["faithful", "fast"])
def test_eq3_on_pixels_reads_the_heightmaps_similarity(mode):
    """eq3.similarity="pixels": Eq. 3's similarity compares the pooled heightmaps (4
    channels), so a goal equal to the current scene gives other GRASP Q than a different goal, and
    the network differs from one whose similarity compares the trunks' features ("shared")."""
    td = observation()
    same_goal = td.clone()
    same_goal["goal_color_heightmap"], same_goal["goal_depth_heightmap"] = td["color_heightmap"], td["depth_heightmap"]
    pixels = qnet(mode=mode, feature_stride=8, eq3=dict(similarity="pixels"))
    shared = qnet(mode=mode, feature_stride=8)
    with torch.no_grad():
        grasp_same = pixels(same_goal.clone())["action_value"][:, 1]
        grasp_other = pixels(td.clone())["action_value"][:, 1]
        grasp_shared = shared(td.clone())["action_value"][:, 1]
        similarity = pixels.network.eq3_similarity.extractor(td["color_heightmap"], td["depth_heightmap"])
    assert similarity.shape[-3] == 4  # the pooled colour and depth, not the trunks' channels
    assert not torch.allclose(grasp_same, grasp_other)
    assert not torch.allclose(grasp_other, grasp_shared)


@pytest.mark.parametrize("mode", ["fast", "faithful"])
def test_q_maps_equal_the_reference_computed_before_the_speed_ups(mode):
    """The decision's speed-ups change no Q value: the network of tests/data/make_reference_q.py
    (seeded weights, fixed inputs) gives the maps committed from commit d21f05a, within float
    tolerance (1e-4 of the maps' range: channels-last convolutions sum in another order)."""
    import sys
    from pathlib import Path

    data = Path(__file__).parent / "data"
    sys.path.insert(0, str(data))
    try:
        import make_reference_q as reference
    finally:
        sys.path.remove(str(data))
    expected = torch.load(data / "reference_q.pt", weights_only=True)[mode]
    q = reference.reference_q(mode)[..., ::2, ::2]
    assert q.shape == expected.shape
    scale = float(expected.max() - expected.min())
    assert scale > 1.0  # the maps are not flat: the comparison has something to compare
    torch.testing.assert_close(q, expected, rtol=0.0, atol=1e-4 * scale)


@pytest.mark.parametrize("mode", ["faithful", "fast"])
def test_lifted_template_changes_only_place_and_keeps_its_rotation_semantics(mode):
    """Eq. 4 on the lifted pixels (eq4.template="lifted"): PUSH and GRASP Q are the window
    template's, PLACE Q differs, and quarter turns of every input still permute the PLACE maps as
    they do with the window template (the mask is cut in each frame as the template is)."""
    td = observation()
    left = torch.rand(td["depth_heightmap"].shape, generator=torch.Generator().manual_seed(1)) < 0.5
    td["depth_heightmap"] = td["grasp_depth_heightmap"] * left  # the other pixels were lifted
    window, lifted = (qnet(mode=mode, eq4=dict(template=t), feature_stride=8) for t in ("window", "lifted"))
    with torch.no_grad():
        q_window, q_lifted = window(td.clone())["action_value"], lifted(td.clone())["action_value"]
        q_turned = lifted(rotated(td, math.pi / 2))["action_value"]
    assert torch.equal(q_window[:, :2], q_lifted[:, :2])
    assert (q_window[:, 2] - q_lifted[:, 2]).abs().max() > 1e-3
    expected = expected_after_rotation(q_lifted, 1, math.pi / 2)
    assert (q_turned[:, 2] - expected[:, 2]).abs().max() <= 1e-4 * q_lifted[:, 2].abs().max()

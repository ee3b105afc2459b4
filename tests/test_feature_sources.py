"""The parts that decide what Eq. 3 and Eq. 4 read (feature_sources) and what PUSH/GRASP make of the goal (goal_inputs)."""

import pytest
import torch

from rearrange.modules import QNetConfig, RearrangeQNet
from rearrange.modules.backbones import FeatureExtractor, PixelFeatures
from rearrange.modules.config import PLACE_FEATURES, SIMILARITY_FEATURES
from rearrange.modules.correlation import grasp_correlation_subtraction
from rearrange.modules.feature_sources import (
    EQ3_SIMILARITY_SOURCES,
    EQ4_FEATURE_SOURCES,
    OwnFeatures,
    SharedTrunkFeatures,
)
from rearrange.modules.goal_inputs import PUSH_GOAL_INPUTS, IgnoreGoal, SubtractGoalMatch
from rearrange.modules.heads import GraspHead, PushHead
from rearrange.testing import random_observation

SIZE = 64


def network(**overrides):
    torch.manual_seed(0)
    settings = dict(backbone="resnet18", num_rotations=4, mode="fast", feature_stride=8)
    settings.update(overrides)
    return RearrangeQNet(QNetConfig(**settings)).eval()


def test_every_config_name_has_a_source():
    assert tuple(EQ4_FEATURE_SOURCES) == PLACE_FEATURES
    assert tuple(EQ3_SIMILARITY_SOURCES) == SIMILARITY_FEATURES


def test_the_shared_source_reads_the_trunks_and_owns_nothing():
    trunks = FeatureExtractor("resnet18", stride=8)
    source = EQ4_FEATURE_SOURCES["shared"](QNetConfig(backbone="resnet18", feature_stride=8), trunks)
    assert isinstance(source, SharedTrunkFeatures) and source.extractor is trunks
    assert source.state_dict() == {} and list(source.parameters()) == []  # the Q network owns the trunks
    goal = torch.randn(1, 4, 3, 8, 8)
    calls = []
    assert source.goal_features(goal, lambda *args: calls.append(args)) is goal and not calls
    assert source.compared_maps(lambda *args: calls.append(args)) == [] and not calls


def test_an_own_source_computes_current_and_goal_with_its_extractor_and_caches_the_goal():
    config = QNetConfig(backbone="resnet18", feature_stride=8, eq3=dict(similarity="pixels"))
    source = EQ3_SIMILARITY_SOURCES["pixels"](config, FeatureExtractor("resnet18", stride=8))
    assert isinstance(source, OwnFeatures) and isinstance(source.extractor, PixelFeatures)
    assert source.extractor.stride == 8
    calls = []
    source.compared_maps(lambda extractor, observation, cache: calls.append((extractor, observation, cache)))
    assert calls == [(source.extractor, "current", None), (source.extractor, "goal", source.goal_cache)]


def test_the_frozen_source_is_a_copy_of_the_trunks_as_built():
    config = QNetConfig(backbone="resnet18", feature_stride=8, eq4=dict(features="frozen"))
    trunks = FeatureExtractor("resnet18", stride=8)
    source = EQ4_FEATURE_SOURCES["frozen"](config, trunks)
    assert source.extractor is not trunks and source.extractor.frozen
    for name, value in trunks.state_dict().items():
        torch.testing.assert_close(source.extractor.state_dict()[name], value, msg=name)


def test_a_state_dict_saved_with_place_trunks_loads_into_eq4_features():
    # saved runs and policy files from before the sources became parts name Eq. 4's trunks place_trunks
    saved = network(eq4=dict(features="frozen"))
    with torch.no_grad():
        for p in saved.network.eq4_features.extractor.parameters():
            p.mul_(1.1)  # unlike the seeded copy a fresh network builds
    old_keys = {
        key.replace("module.eq4_features.extractor.", "module.place_trunks."): value
        for key, value in saved.state_dict().items()
    }
    assert any(key.startswith("module.place_trunks.") for key in old_keys)
    loaded = network(eq4=dict(features="frozen"))
    loaded.load_state_dict(old_keys)  # strict: every key found its module
    td = random_observation(1, SIZE, holding=True, generator=torch.Generator().manual_seed(3))
    with torch.no_grad():
        torch.testing.assert_close(loaded(td.clone())["action_value"], saved(td.clone())["action_value"])


def test_ignore_goal_passes_the_features_and_gathers_nothing():
    features = torch.randn(2, 6, 4, 4)
    part = IgnoreGoal()
    assert part(features, torch.randn(2, 6, 4, 4)) is features
    assert part.goal_inputs(lambda: 1 / 0) == []  # never asks for the goal


def test_subtract_goal_match_is_eq3():
    current, goal = torch.rand(2, 6, 5, 5), torch.rand(2, 6, 5, 5)
    part = SubtractGoalMatch(window=3, centred=False)
    torch.testing.assert_close(part(current, goal), grasp_correlation_subtraction(current, goal, 3, False))
    assert part.goal_inputs(lambda: ["goal"]) == ["goal"]


def test_the_push_head_sees_the_goal_only_with_push_correlation():
    torch.manual_seed(0)
    features, goal, other_goal = torch.rand(2, 6, 4, 4), torch.rand(2, 6, 4, 4), torch.rand(2, 6, 4, 4)
    for switch, sees_goal in ((False, False), (True, True)):
        torch.manual_seed(1)
        head = PushHead(6, hidden=3, kernel_size=1, goal_input=PUSH_GOAL_INPUTS[switch](3, True)).eval()
        with torch.no_grad():
            changed = not torch.allclose(head(features, goal), head(features, other_goal))
        assert changed == sees_goal, switch


def test_the_grasp_head_ignores_the_goal_with_eq3_switched_off():
    torch.manual_seed(0)
    head = GraspHead(6, hidden=3, kernel_size=1).eval()
    features, goal = torch.rand(2, 6, 4, 4), torch.rand(2, 6, 4, 4)
    with torch.no_grad():
        on = head(features, goal)
        head.grasp_correlation = False
        assert isinstance(head.goal_input, IgnoreGoal)
        off = head(features, goal)
        torch.testing.assert_close(off, head(features, torch.rand(2, 6, 4, 4)))
    assert not torch.allclose(on, off)


def _one_colour_block(rows, cols, colour=0.5):
    """A 64 x 64 heightmap pair: a 4 cm high block of ``colour`` on the grey table."""
    depth = torch.zeros(1, 1, SIZE, SIZE)
    depth[..., rows[0] : rows[1], cols[0] : cols[1]] = 0.04
    color = torch.full((1, 3, SIZE, SIZE), 0.55)
    color[..., rows[0] : rows[1], cols[0] : cols[1]] = colour
    return color, depth


def s(source_name, current, goal):
    """Eq. 3's s (source ``source_name``, 8-pixel cells, window 3) at the four cells the 16-pixel
    square of ``_one_colour_block((24, 40), (24, 40))`` covers: 1 - phi'/phi for phi = 1."""
    source = EQ3_SIMILARITY_SOURCES[source_name](QNetConfig(backbone="resnet18", feature_stride=8), None)
    scenes = {"current": current, "goal": goal}
    maps = source.compared_maps(lambda extractor, observation, cache: extractor(*scenes[observation]))
    ones = torch.ones(1, 2, SIZE // 8, SIZE // 8)
    return (1 - SubtractGoalMatch(window=3, centred=True)(ones, ones, *maps))[0, 0, 3:5, 3:5].mean().item()


def test_pixel_shapes_tell_two_one_colour_objects_apart_where_pooled_pixels_cannot():
    square, bar = _one_colour_block((24, 40), (24, 40)), _one_colour_block((28, 36), (12, 52))
    red_square = _one_colour_block((24, 40), (24, 40), colour=0.9)
    assert s("pixels", square, bar) > 0.99  # one colour, one height: the pooled cells match
    assert s("pixel_shapes", square, bar) < 0.7  # the layout of heights around them does not
    assert s("pixel_shapes", square, square) > 0.99  # the object at its own goal still matches
    assert s("pixel_shapes", square, red_square) < 0.5  # and colour still counts, as with "pixels"
    assert abs(s("pixel_shapes", square, red_square) - s("pixels", square, red_square)) < 0.05


def test_eq3_on_height_kernels_tells_two_one_colour_heights_apart_where_pooled_pixels_cannot():
    tall, low = _one_colour_block((24, 40), (24, 40)), _one_colour_block((24, 40), (24, 40))
    low[1][low[1] > 0] = 0.025  # the same square of the same colour, 2.5 cm high instead of 4
    bar, red = _one_colour_block((28, 36), (12, 52)), _one_colour_block((24, 40), (24, 40), colour=0.9)
    assert s("pixels", tall, low) > 0.98  # one depth channel, centred: the heights scale away
    for name in ("pixel_heights", "pixel_shape_heights"):
        assert s(name, tall, low) < 0.7, name  # as kernel responses they do not
        assert s(name, tall, tall) > 0.99, name  # the object at its own goal still matches
        assert s(name, tall, red) < 0.5, name  # and colour still counts
    assert s("pixel_heights", tall, bar) > 0.99  # one height, one colour: only the shape gate
    assert s("pixel_shape_heights", tall, bar) < 0.7  # ... tells the square from the bar


def _grey_block(height):
    depth = torch.zeros(1, 1, SIZE, SIZE)
    depth[..., 24:40, 24:40] = height
    color = torch.full((1, 3, SIZE, SIZE), 0.55)
    color[..., 24:40, 24:40] = 0.5
    return color, depth


def test_height_kernels_let_eq4_tell_a_3_cm_block_from_a_4_5_cm_one():
    from rearrange.modules.correlation import centre, template_similarity

    def match(height_levels, template_height, goal_height):
        pixels = PixelFeatures(4, None, 6, height_levels)
        template = centre(pixels(*_grey_block(template_height)))[:, None, :, 4:11, 4:11]  # the block's 7 cells
        return template_similarity(template, centre(pixels(*_grey_block(goal_height))))[0, 0, 7, 7].item()

    assert match(None, 0.03, 0.045) > 0.95  # one depth channel: a cosine cannot see the scale
    assert match(7, 0.03, 0.045) < 0.75  # height kernels: 1.5 cm apart no longer match
    assert match(7, 0.03, 0.03) > 0.99
    assert PixelFeatures(4, None, 6, 7).out_channels == 216 + 7
    with pytest.raises(ValueError, match="height_levels=8 is not supported"):
        PixelFeatures(4, None, 6, 8)
    with pytest.raises(ValueError, match="eq4.height_levels=7 is for eq4.features='pixels'"):
        QNetConfig(eq4=dict(height_levels=7))

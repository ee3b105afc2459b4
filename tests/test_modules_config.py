"""QNetConfig validates every value and names the bad one with the allowed ones."""

from dataclasses import replace

import pytest

from rearrange.modules import QNetConfig, RearrangeQNet


@pytest.mark.parametrize(
    "field, value, allowed",
    [
        ("backbone", "foo", "densenet121"),
        ("mode", "slow", "faithful"),
        ("fast_frames", 3, "[1, 2, 4]"),
        ("grasp_correlation", "maybe", "'on'/'off'"),
        ("place_depth_correlation", 2, "'on'/'off'"),
        ("num_rotations", 0, ">= 1"),
        ("head_kernel_size", 2, "odd"),
        ("place_crop_cells", 4, "odd"),
        ("grasp_similarity_window", 0, "odd"),
        ("occupancy_height", -0.1, ">= 0"),
        ("place_occupancy_weight", 0.0, "> 0"),
        ("place_occupancy_weight", float("nan"), "finite"),
        ("place_occupancy_weight", True, "number"),
        ("goal_match_temperature", 0.0, "> 0"),
        ("device", "gpu0", "torch device"),
        ("weights", 3, "'imagenet'"),
        ("feature_stride", 4, "[8, 16, 32]"),
        ("centre_correlations", "yes", "True or False"),
        ("place_features", "trained", "['shared', 'frozen', 'pixels']"),
        ("place_template", "object", "['window', 'lifted', 'outlined']"),
        ("place_pixel_stride", 3, "[2, 4, 8, 16, 32] or None"),
        ("place_pixel_stride", 4, "for place_features='pixels', not 'shared'"),
        ("place_colour_levels", 7, "[2, 3, 4, 5, 6] or None"),
        ("place_colour_levels", 6, "for place_features='pixels', not 'shared'"),
    ],
)
def test_bad_value_raises_naming_value_and_allowed(field, value, allowed):
    with pytest.raises(ValueError) as err:
        QNetConfig(**{field: value})
    assert f"{field}={value!r}" in str(err.value)
    assert allowed in str(err.value)


def test_an_occupancy_weight_needs_the_occupancy_term():
    with pytest.raises(ValueError, match="place_occupancy_weight=3.0 weighs Eq. 4's occupancy term"):
        QNetConfig(place_occupancy_weight=3.0, place_depth_correlation="off")
    assert QNetConfig(place_occupancy_weight=1.0, place_depth_correlation="off").place_occupancy_weight == 1.0


def test_rotations_must_split_into_fast_frames():
    with pytest.raises(ValueError, match=r"num_rotations=6 must be a multiple of fast_frames=4.*\[1, 2\]"):
        QNetConfig(mode="fast", num_rotations=6)
    assert QNetConfig(mode="faithful", num_rotations=6).num_rotations == 6  # faithful has no such limit


def test_fast_mode_rejects_a_1x1_head_that_cannot_tell_rotations_apart():
    with pytest.raises(ValueError, match="head_kernel_size=1"):
        QNetConfig(mode="fast", num_rotations=16, head_kernel_size=1)
    assert QNetConfig(mode="fast", num_rotations=4, head_kernel_size=1).kernel_size == 1  # frames only


def test_switches_accept_on_off_and_kernel_defaults_by_mode():
    config = QNetConfig(grasp_correlation="off", place_depth_correlation="on")
    assert config.grasp_correlation is False and config.place_depth_correlation is True
    assert QNetConfig(mode="faithful").kernel_size == 1  # the paper's 1x1 heads
    assert QNetConfig(mode="fast").kernel_size == 3
    with pytest.raises(ValueError, match="backbone='bar'"):
        replace(config, backbone="bar")  # replace re-validates


def test_from_dict_rejects_unknown_fields():
    assert QNetConfig.from_dict({"backbone": "vgg16"}).backbone == "vgg16"
    with pytest.raises(ValueError, match=r"unknown QNetConfig field\(s\) \['colour'\]"):
        QNetConfig.from_dict({"colour": 1})


def test_network_constructor_validates_overrides():
    with pytest.raises(ValueError, match=r"backbone='foo' is not supported: allowed \['densenet121'"):
        RearrangeQNet(backbone="foo")


def test_place_pixel_stride_sets_the_cells_eq4_matches_in():
    net = RearrangeQNet(
        QNetConfig(backbone="resnet18", feature_stride=8, place_features="pixels", place_pixel_stride=4)
    )
    assert net.network.eq4_features.extractor.stride == 4 and net.network.features.stride == 8  # the trunks keep theirs
    assert (
        RearrangeQNet(QNetConfig(backbone="resnet18", place_features="pixels")).network.eq4_features.extractor.stride
        == 32
    )

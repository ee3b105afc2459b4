"""QNetConfig validates every value and names the bad one with the allowed ones."""

from dataclasses import fields, replace

import pytest

from rearrange.modules import QNetConfig, RearrangeQNet
from rearrange.modules.config import RENAMED_FIELDS, Eq3Config, Eq4Config


@pytest.mark.parametrize(
    "field, value, allowed",
    [
        ("backbone", "foo", "densenet121"),
        ("mode", "slow", "faithful"),
        ("fast_frames", 3, "[1, 2, 4]"),
        ("eq3.grasp", "maybe", "'on'/'off'"),
        ("eq4.occupancy", 2, "'on'/'off'"),
        ("num_rotations", 0, ">= 1"),
        ("head_kernel_size", 2, "odd"),
        ("eq4.crop_cells", 4, "odd"),
        ("eq3.window", 0, "odd"),
        ("eq4.occupancy_height", -0.1, ">= 0"),
        ("eq4.occupancy_weight", 0.0, "> 0"),
        ("eq4.occupancy_weight", float("nan"), "finite"),
        ("eq4.occupancy_weight", True, "number"),
        ("eq4.own_goal_temperature", 0.0, "> 0"),
        ("device", "gpu0", "torch device"),
        ("weights", 3, "'imagenet'"),
        ("feature_stride", 4, "[8, 16, 32]"),
        ("centre_correlations", "yes", "True or False"),
        ("eq4.features", "trained", "['shared', 'frozen', 'pixels']"),
        ("eq4.template", "object", "['window', 'lifted', 'outlined']"),
        ("eq4.pixel_stride", 3, "[2, 4, 8, 16, 32] or None"),
        ("eq4.pixel_stride", 4, "for eq4.features='pixels', not 'shared'"),
        ("eq4.colour_levels", 7, "[2, 3, 4, 5, 6] or None"),
        ("eq4.colour_levels", 6, "for eq4.features='pixels', not 'shared'"),
    ],
)
def test_bad_value_raises_naming_value_and_allowed(field, value, allowed):
    section, _, name = field.rpartition(".")
    with pytest.raises(ValueError) as err:
        QNetConfig(**({section: {name: value}} if section else {name: value}))
    assert f"{field}={value!r}" in str(err.value)
    assert allowed in str(err.value)


def test_an_occupancy_weight_needs_the_occupancy_term():
    with pytest.raises(ValueError, match="eq4.occupancy_weight=3.0 weighs Eq. 4's occupancy term"):
        Eq4Config(occupancy_weight=3.0, occupancy="off")
    assert Eq4Config(occupancy_weight=1.0, occupancy="off").occupancy_weight == 1.0


def test_rotations_must_split_into_fast_frames():
    with pytest.raises(ValueError, match=r"num_rotations=6 must be a multiple of fast_frames=4.*\[1, 2\]"):
        QNetConfig(mode="fast", num_rotations=6)
    assert QNetConfig(mode="faithful", num_rotations=6).num_rotations == 6  # faithful has no such limit


def test_fast_mode_rejects_a_1x1_head_that_cannot_tell_rotations_apart():
    with pytest.raises(ValueError, match="head_kernel_size=1"):
        QNetConfig(mode="fast", num_rotations=16, head_kernel_size=1)
    assert QNetConfig(mode="fast", num_rotations=4, head_kernel_size=1).kernel_size == 1  # frames only


def test_switches_accept_on_off_and_kernel_defaults_by_mode():
    config = QNetConfig(eq3=Eq3Config(grasp="off"), eq4={"occupancy": "on"})
    assert config.eq3.grasp is False and config.eq4.occupancy is True
    assert QNetConfig(mode="faithful").kernel_size == 1  # the paper's 1x1 heads
    assert QNetConfig(mode="fast").kernel_size == 3
    with pytest.raises(ValueError, match="backbone='bar'"):
        replace(config, backbone="bar")  # replace re-validates


def test_from_dict_rejects_unknown_fields():
    assert QNetConfig.from_dict({"backbone": "vgg16"}).backbone == "vgg16"
    with pytest.raises(ValueError, match=r"unknown QNetConfig field\(s\) \['colour'\]"):
        QNetConfig.from_dict({"colour": 1})
    with pytest.raises(ValueError, match=r"unknown eq4 field\(s\) \['place_template'\]: allowed \[.*'template'"):
        QNetConfig.from_dict({"eq4": {"place_template": "lifted"}})  # an old name inside its new section


def test_the_old_flat_names_load_into_their_sections():
    old = QNetConfig.from_dict({"place_template": "lifted", "grasp_correlation": "off", "goal_match_dilation": 2})
    assert (old.eq4.template, old.eq3.grasp, old.eq4.own_goal_dilation) == ("lifted", False, 2)
    assert old == QNetConfig(eq3={"grasp": False}, eq4={"template": "lifted", "own_goal_dilation": 2})
    both = QNetConfig.from_dict({"place_crop_cells": 5, "eq4": {"template": "lifted"}})  # the two merge
    assert (both.eq4.crop_cells, both.eq4.template) == (5, "lifted")
    with pytest.raises(ValueError, match="place_template and model.eq4.template are one setting"):
        QNetConfig.from_dict({"place_template": "lifted", "eq4": {"template": "window"}})
    assert set(RENAMED_FIELDS) & {f.name for f in fields(QNetConfig)} == set()  # no field under two names


def test_network_constructor_validates_overrides():
    with pytest.raises(ValueError, match=r"backbone='foo' is not supported: allowed \['densenet121'"):
        RearrangeQNet(backbone="foo")


def test_place_pixel_stride_sets_the_cells_eq4_matches_in():
    net = RearrangeQNet(QNetConfig(backbone="resnet18", feature_stride=8, eq4=dict(features="pixels", pixel_stride=4)))
    assert net.network.eq4_features.extractor.stride == 4 and net.network.features.stride == 8  # the trunks keep theirs
    assert (
        RearrangeQNet(
            QNetConfig(backbone="resnet18", eq4=dict(features="pixels"))
        ).network.eq4_features.extractor.stride
        == 32
    )

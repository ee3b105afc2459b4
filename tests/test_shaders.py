"""The cameras' lean shader pack renders what ManiSkill's ``minimal`` pack renders, bit for bit."""

import shutil
from pathlib import Path

import numpy as np
import pytest
import sapien
from mani_skill.render.shaders import PREBUILT_SHADER_CONFIGS

from rearrange.envs import RearrangeEnv, shaders, task

KEYS = ("color_heightmap", "depth_heightmap", "goal_color_heightmap", "goal_depth_heightmap")


def _render(seed: int) -> dict:
    env = RearrangeEnv(num_objects=4, seed=seed, shapes="all")
    try:
        td = env.reset()
        frames = {key: td[key].numpy() for key in KEYS}
        frames["third_person"] = env.task.render_rgb_array()[0].cpu().numpy()  # the demo videos' camera
        frames["rgb"] = env.task.capture_rgbd().rgb
        return frames
    finally:
        env.close()


def test_the_lean_pack_renders_the_images_of_minimal(monkeypatch):
    assert shaders.camera_shader_config().shader_pack.endswith(f"/{shaders.PACK}")  # the lean pack is in use
    lean = _render(seed=5)
    monkeypatch.setattr(task, "camera_shader_config", lambda: PREBUILT_SHADER_CONFIGS["minimal"])
    minimal = _render(seed=5)
    for key, image in minimal.items():
        assert image.any(), key  # something was rendered
        np.testing.assert_array_equal(lean[key], image, err_msg=key)


def test_an_edit_that_does_not_apply_is_named_and_the_cameras_fall_back_to_minimal(tmp_path, monkeypatch):
    source = Path(sapien.__file__).parent / "vulkan_shader"
    for folder in ("minimal", "common"):
        shutil.copytree(source / folder, tmp_path / folder)
    assert "lean/gbuffer.frag" in shaders.lean_pack_sources(tmp_path)
    frag = tmp_path / "minimal" / "composite0.frag"
    frag.write_text(frag.read_text().replace("uniform sampler2D samplerBRDFLUT;", "uniform sampler2D samplerLUT;"))
    with pytest.raises(ValueError, match=r"composite0\.frag: expected .*samplerBRDFLUT.* once, found it 0 times"):
        shaders.lean_pack_sources(tmp_path)

    monkeypatch.setattr(shaders.sapien, "__file__", str(tmp_path / "__init__.py"))
    shaders.camera_shader_config.cache_clear()
    try:
        with pytest.warns(UserWarning, match="rendering with SAPIEN's 'minimal' shader pack"):
            assert shaders.camera_shader_config() is PREBUILT_SHADER_CONFIGS["minimal"]
    finally:
        shaders.camera_shader_config.cache_clear()

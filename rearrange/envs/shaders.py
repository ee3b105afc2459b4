"""The cameras' shader pack: ManiSkill's ``minimal`` pack without its BRDF lookup table.

The ``minimal`` pack samples a split-sum BRDF table for the specular light of an environment map.
SAPIEN builds that table with a compute shader the first time a process renders, and on a CPU
renderer (lavapipe, these machines' Vulkan) that takes 6 s on two threads and 11 s on the one a
worker renders with: more than the rest of an env's start, paid by every process that renders.

The table only scales light that comes from the environment map, and the task sets none, so the
term is zero with or without it: the ``lean`` pack is ``minimal`` with that lookup replaced by zero
and its binding removed, and renders the same images bit for bit (``tests/test_env.py`` compares
them). It is written once from the installed SAPIEN's own ``minimal`` sources into
``$REARRANGE_CACHE/shaders``; if those sources ever differ from what the edit expects, the cameras
fall back to ``minimal`` with a warning (slower to start, the same images).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import warnings
from pathlib import Path

import sapien
from mani_skill.render.shaders import PREBUILT_SHADER_CONFIGS, ShaderConfig

from .cache import cache_dir, write_folder_once

PACK = "lean"
# (file, text, replacement): each text must occur exactly once in SAPIEN's ``minimal`` pack
EDITS = (
    ("minimal/gbuffer.frag", "layout(set = 3, binding = 8) uniform sampler2D samplerBRDFLUT;\n", ""),
    (
        "minimal/gbuffer.frag",
        "vec2 envBRDF = texture(samplerBRDFLUT, vec2(roughness, dotNV)).xy;",
        "vec2 envBRDF = vec2(0.0);  // no environment map, no specular image-based light",
    ),
    ("minimal/composite0.frag", "layout(set = 2, binding = 8) uniform sampler2D samplerBRDFLUT;\n", ""),
)
# what ManiSkill sets for a pack named "minimal" (``set_shader_pack``); the lean pack needs the same
PICTURE_FORMATS = {"Color": "r8g8b8a8unorm", "ColorRaw": "r8g8b8a8unorm", "PositionSegmentation": "r16g16b16a16sint"}


def lean_pack_sources(shader_root: Path) -> dict[str, str]:
    """{relative path: text} of the lean pack (``lean/...`` and the ``common/...`` it includes), made
    from SAPIEN's ``minimal`` pack under ``shader_root``. Raises ValueError naming the file and the
    text when an edit does not apply exactly once."""
    files = {}
    for folder in ("minimal", "common"):
        for path in sorted((shader_root / folder).iterdir()):
            files[f"{folder}/{path.name}"] = path.read_text()
    for name, text, replacement in EDITS:
        count = files[name].count(text)
        if count != 1:
            raise ValueError(f"{shader_root / name}: expected {text.strip()!r} once, found it {count} times")
        files[name] = files[name].replace(text, replacement)
    return {name.replace("minimal/", f"{PACK}/", 1): text for name, text in files.items()}


@functools.cache
def camera_shader_config() -> ShaderConfig:
    """ManiSkill's ``minimal`` shader config pointed at the lean pack (written on first use)."""
    minimal = PREBUILT_SHADER_CONFIGS["minimal"]
    try:
        files = lean_pack_sources(Path(sapien.__file__).parent / "vulkan_shader")
    except (OSError, ValueError) as error:
        warnings.warn(f"rendering with SAPIEN's 'minimal' shader pack, not the lean one: {error}", stacklevel=2)
        return minimal
    digest = hashlib.sha1("\0".join(f"{k}\0{v}" for k, v in sorted(files.items())).encode()).hexdigest()[:16]
    folder = write_folder_once(cache_dir("shaders") / f"{PACK}_{digest}", files)
    return dataclasses.replace(minimal, shader_pack=str(folder / PACK))


def set_picture_formats() -> None:
    """The texture formats the cameras' images are read in, those of ``minimal``. ManiSkill sets them
    only for a pack of that name, and SAPIEN keeps them globally, so the task sets them before it
    builds its cameras."""
    for texture, fmt in PICTURE_FORMATS.items():
        sapien.render.set_picture_format(texture, fmt)

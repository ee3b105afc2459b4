"""How the subpackages import their public names on first use (PEP 562's module ``__getattr__``):
importing ``rearrange.envs`` or ``rearrange.modules`` loads no torch or simulator until a name that
needs them is read."""

from __future__ import annotations

import importlib
from typing import Callable


def lazy_getattr(package: str, names: dict[str, str], fallback: Callable[[str], object] | None = None):
    """A module ``__getattr__`` for ``package``: each of ``names`` (public name -> the submodule that
    defines it) is imported from its submodule when first read; any other name goes to
    ``fallback(name)`` if given, else is an AttributeError."""

    def __getattr__(name: str):
        if name in names:
            return getattr(importlib.import_module(f".{names[name]}", package), name)
        if fallback is not None:
            return fallback(name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__

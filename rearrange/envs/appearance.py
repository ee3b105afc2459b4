"""How the objects of an episode look: their own colours, one colour, a palette, or look-alikes.

``EnvConfig.appearance`` (and ``rearrange eval --appearance``) is one of:

- ``random``: the objects' own colours (generated objects' random saturated colours; a scene file's
  colours). The default, and what training sees unless its config says otherwise;
- ``one``: every object RGB (0.5, 0.5, 0.5), a grey near the table's 0.55; ``one:R,G,B`` another RGB
  in [0, 1]; ``one:random`` one random colour per episode, the same for every object;
- ``palette:NAME``: each object a colour of a named palette (``PALETTES``), drawn per episode.
  ``tab10`` (matplotlib's Tableau 10) is held out from all training (``HELD_OUT_APPEARANCES``);
- ``lookalike``: one random base colour per episode, each object's RGB within +-0.05 of it per channel;
- ``mixed``: per episode, the objects' own colours (half the episodes), ``one:random`` or
  ``lookalike`` (a quarter each): for training that cannot lean on colour alone.

Only the colours change: the same scenario seed gives the same objects, sizes and poses under
every appearance, so that one set of scenes can be played in each. The colours are drawn from
their own seeded stream (the scenario seed and the appearance), never from the scenario's.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .objects import _random_color

APPEARANCE_KINDS = ("random", "one", "palette", "lookalike", "mixed")
GREY = (0.5, 0.5, 0.5)
LOOKALIKE_SPREAD = 0.05  # per RGB channel, around the episode's base colour

PALETTES = {
    # matplotlib's Tableau 10 ("tab10"), the colours of its default colour cycle
    "tab10": (
        (0.122, 0.467, 0.706),
        (1.000, 0.498, 0.055),
        (0.173, 0.627, 0.173),
        (0.839, 0.153, 0.157),
        (0.580, 0.404, 0.741),
        (0.549, 0.337, 0.294),
        (0.890, 0.467, 0.761),
        (0.498, 0.498, 0.498),
        (0.737, 0.741, 0.133),
        (0.090, 0.745, 0.812),
    ),
}
HELD_OUT_APPEARANCES = ("palette:tab10",)  # never drawn in training or pretraining
APPEARANCE_FORMS = ("random", "one", "one:R,G,B", "one:random", "lookalike", "mixed") + tuple(
    f"palette:{p}" for p in PALETTES
)


@dataclass(frozen=True)
class Appearance:
    """A parsed ``EnvConfig.appearance``: ``kind`` in random / one / palette / lookalike."""

    kind: str
    rgb: tuple[float, float, float] | None = None  # 'one' with a fixed colour
    palette: str | None = None

    @property
    def keeps_own_colours(self) -> bool:
        return self.kind == "random"

    def colours(self, count: int, scenario_seed: int) -> list[tuple[float, float, float]]:
        """The ``count`` objects' colours in the episode with ``scenario_seed``."""
        rng = np.random.default_rng([int(scenario_seed), 0xC0102, APPEARANCE_KINDS.index(self.kind)])
        if self.kind == "one":
            rgb = self.rgb if self.rgb is not None else _random_color(rng)
            return [rgb] * count
        if self.kind == "palette":
            colours = PALETTES[self.palette]
            return [colours[int(i)] for i in rng.integers(len(colours), size=count)]
        base = np.asarray(_random_color(rng))
        offsets = rng.uniform(-LOOKALIKE_SPREAD, LOOKALIKE_SPREAD, size=(count, 3))
        return [tuple(float(c) for c in np.clip(base + o, 0.0, 1.0)) for o in offsets]

    def recolour(self, scenario, scenario_seed: int):
        """``scenario`` with its objects in this appearance's colours (unchanged for ``random``)."""
        if self.kind == "mixed":
            rng = np.random.default_rng([int(scenario_seed), 0xC0102, APPEARANCE_KINDS.index("mixed")])
            return MIXED_APPEARANCES[int(rng.integers(len(MIXED_APPEARANCES)))].recolour(scenario, scenario_seed)
        if self.keeps_own_colours:
            return scenario
        colours = self.colours(scenario.num_objects, scenario_seed)
        objects = tuple(replace(spec, color=colour) for spec, colour in zip(scenario.objects, colours))
        return replace(scenario, objects=objects)


def parse_appearance(text: str) -> Appearance:
    """``EnvConfig.appearance`` -> ``Appearance``; a ValueError names the bad value and the allowed forms."""
    allowed = f"allowed: {', '.join(APPEARANCE_FORMS)}"
    if not isinstance(text, str):
        raise ValueError(f"appearance={text!r} must be a string; {allowed}")
    kind, _, argument = text.partition(":")
    if kind in ("random", "lookalike", "mixed") and not argument:
        return Appearance(kind)
    if kind == "one":
        if argument in ("", "grey", "gray"):
            return Appearance("one", GREY)
        if argument == "random":
            return Appearance("one")
        try:
            rgb = tuple(float(c) for c in argument.split(","))
        except ValueError:
            rgb = ()
        if len(rgb) != 3 or not all(0.0 <= c <= 1.0 for c in rgb):
            raise ValueError(f"appearance={text!r}: 'one:R,G,B' takes three numbers in [0, 1]; {allowed}")
        return Appearance("one", rgb)
    if kind == "palette" and argument in PALETTES:
        return Appearance("palette", palette=argument)
    raise ValueError(f"appearance={text!r} is not an appearance; {allowed}")


# what ``mixed`` plays, one per episode: own colours half the time, one colour or look-alikes a quarter each
MIXED_APPEARANCES = (Appearance("random"), Appearance("random"), Appearance("one"), Appearance("lookalike"))

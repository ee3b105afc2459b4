"""The policy that ships with the repository, and the card that says what it is.

``pretrained/`` at the repository's root holds one policy file of ``rearrange export`` (the CPU
recipe, trained once) and its card, a JSON file of the same name: the commands that trained,
exported and evaluated it, the commit, the training time and its protocol result. A demo's caption
and header quote the card, so that one good episode is not read as the policy's rate.
"""

from __future__ import annotations

import json
from pathlib import Path

SHIPPED_POLICY = Path(__file__).resolve().parents[2] / "pretrained" / "cpu_recipe_seed0.pt"
"""The shipped policy file (``pretrained/`` of a clone: an editable install, as ``scripts/setup.sh``
makes, finds it)."""


def shipped_policy() -> Path:
    """``SHIPPED_POLICY``, or a ``ValueError`` saying where it is looked for."""
    if not SHIPPED_POLICY.is_file():
        raise ValueError(
            f"the shipped policy {SHIPPED_POLICY} is not here: it comes with a clone of the repository "
            "(pretrained/), installed with `pip install -e .`; or give --policy-file FILE"
        )
    return SHIPPED_POLICY


def policy_card(policy_file: str | Path) -> dict | None:
    """The card beside ``policy_file`` (same name, ``.json``), or None where it has none."""
    card = Path(policy_file).with_suffix(".json")
    if not card.is_file():
        return None
    try:
        return json.loads(card.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{card} is not valid JSON ({err})") from None


def card_summary(card: dict) -> str:
    """One line of a card's protocol result: 'protocol: 290/300 completed (96.7%), 50 per setting,
    novel shapes, seed base 60000, panda'; 'not evaluated yet' where the card has none."""
    result = card.get("protocol")
    if not result:
        return "protocol result: not evaluated yet"
    done, total = result["completed"], result["episodes"]
    shapes = "novel" if result["shapes"] == "test" else result["shapes"]
    return (
        f"protocol: {done}/{total} completed ({100 * done / total:.1f}%), {result['episodes_per_setting']} per "
        f"setting, {shapes} shapes, seed base {result['seed_base']}, {result['robot']}"
    )

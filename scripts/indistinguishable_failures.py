"""Count the failed episodes whose misplaced objects include a pair the heightmaps cannot tell apart.

Two objects are indistinguishable when they are of the same family and every dimension is within
3 mm (in one colour, nothing else tells them apart). Such episodes still fail (the completion rule
is each object within the threshold of its own goal); this counts them separately. The scenarios
are rebuilt from each record's seed (seeded: the same objects as played).

    python scripts/indistinguishable_failures.py runs/generalisation_dev/shipped/one/protocol.json ...

A file is a ``protocol.json`` (``rearrange eval --protocol``) or one setting's ``--out`` JSON.
"""

from __future__ import annotations

import itertools
import sys

from rearrange.envs.config import EnvConfig
from rearrange.evaluation.protocol import read_results

TOLERANCE_M = 0.003


def indistinguishable(a, b) -> bool:
    return a.family == b.family and all(abs(x - y) <= TOLERANCE_M for x, y in zip(a.size, b.size, strict=True))


def count(path: str) -> dict:
    """{setting: (failed episodes, of them with an indistinguishable misplaced pair)}."""
    results = read_results(path)
    counts = {}
    for name, result in results.items():
        env = EnvConfig(scenario=result["scenario"], num_objects=result["num_objects"], shapes=result["shapes"])
        failed = [r for r in result["records"] if not r["completed"]]
        alike = 0
        for record in failed:
            objects = env.episode_scenario(record["scenario_seed"]).objects
            pairs = itertools.combinations(record["diagnostics"].get("misplaced", []), 2)
            alike += any(indistinguishable(objects[i], objects[j]) for i, j in pairs)
        counts[name] = (len(failed), alike)
    return counts


if __name__ == "__main__":
    for path in sys.argv[1:]:
        counts = count(path)
        total = [sum(v[k] for v in counts.values()) for k in (0, 1)]
        print(f"{path}: {counts}; {total[1]} of {total[0]} failed episodes")

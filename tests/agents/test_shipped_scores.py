"""Each shipped model, re-scored on the first held-out episodes of its recorded score
(stressbot_gym/models/scores.json).

``benchmarks/ladder.py`` recorded every score on episodes ``reset(seed=seed + i)``, ``i < episodes``. The
first :data:`EPISODES` of them are a subset of those, so what they give here must fit the record exactly:
no more failures (or successes) than the record has in all, and no collision where the record has none.
A model file that changed, or an env or policy wrapper whose behaviour drifted, breaks one of these.
"""

from __future__ import annotations

import csv
import hashlib
import json
from pathlib import Path

import pytest

import evaluate

ROOT = Path(__file__).resolve().parents[2]
SCORES = json.loads((ROOT / "stressbot_gym" / "models" / "scores.json").read_text())
EPISODES = 10
# (file, record): a rung model's one record, or one per rung for the generalist ("rungs")
RECORDS = [
    (name, record)
    for name, entry in sorted(SCORES.items())
    for record in (entry["rungs"].values() if "rungs" in entry else [entry])
]


@pytest.mark.slow
@pytest.mark.parametrize(("name", "record"), RECORDS, ids=[f"{n}-{r['env_id']}" for n, r in RECORDS])
def test_a_shipped_model_re_scores_within_its_record(name: str, record: dict, tmp_path: Path, capsys) -> None:
    path = ROOT / "stressbot_gym" / "models" / name
    assert hashlib.sha256(path.read_bytes()).hexdigest() == record["sha256"], "the model file changed"
    out = tmp_path / "out"
    argv = ["--env", record["env_id"], "--episodes", str(EPISODES), "--seed", str(record["seed"])]
    argv += ["--policies", str(path), "--out", str(out), "--no-plots", "--no-progress"]
    assert evaluate.main(argv) == 0, capsys.readouterr().err
    with open(out / "episodes.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert sorted(int(r["episode"]) for r in rows) == list(range(EPISODES))
    successes = sum(r["success"] in ("True", "1") for r in rows)
    recorded = round(record["success_rate"] * record["episodes"])
    assert successes <= recorded and EPISODES - successes <= record["episodes"] - recorded, (
        f"{successes} of the first {EPISODES} episodes succeeded; the record has {recorded} of "
        f"{record['episodes']}"
    )
    collisions = sum(float(r["collisions"]) for r in rows)
    assert collisions <= record["collisions_mean"] * record["episodes"], collisions

"""``python -m companion.bench --no-loop``: the offline decision table, with each policy asked
as the companion asks it (``act()`` timed, ``background()`` after it timed apart)."""

from __future__ import annotations

import json
import subprocess
import sys


def test_the_offline_bench_times_act_and_background_apart():
    out = subprocess.run([sys.executable, "-m", "companion.bench", "--no-loop", "--policies", "bayes,greedy",
                          "--episodes", "1", "--max-slots", "15", "--json"],
                         capture_output=True, text=True, timeout=300, check=True).stdout
    rows = {r["policy"]: r for r in map(json.loads, out.splitlines())}
    assert set(rows) == {"bayes", "greedy"}
    for r in rows.values():
        assert r["decisions"] == 15 and r["decision_ms_median"] > 0.0 and r["decision_ms_p99"] >= r["decision_ms_median"]
    # bayes has background work (one call after each decision); greedy has none
    assert rows["bayes"]["background_ms_median"] > 0.0
    assert rows["greedy"]["background_ms_median"] is None

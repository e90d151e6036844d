"""Machine-tending episodes as engine trials: the row gives back the same result, an error
row a failed episode that the bench row counts."""

from __future__ import annotations

import json
import math

from tendtree.experiments.machine_tending import MachineTendingResult, bench_row, example_cell
from tendtree.experiments.machine_tending_trials import episode_spec, result_of
from tendtree.skills.jsonio import json_native


def test_a_row_travels_as_json_and_gives_back_the_same_result():
    res = MachineTendingResult(
        success=False,
        steps={"insert A": True, "extract A": False},
        truth={"insert A": "", "extract A": "the part is still in A"},
        tree_success=False,
        reason="extract A: timeout",
        max_force_n={"A": 12.5, "B": math.nan},
        offsets_mm={"A": (2.5, -1.0), "B": (0.0, 3.0)},
        episode_time_s=41.25,
        seed=7,
        recovered=[("insert A", "retry")],
    )
    spec = episode_spec(example_cell(), 7, "spiral")
    row = json.loads(json.dumps({"key": spec["key"], "result": json_native(res.summary())}))
    back = result_of(row, spec)
    assert back.max_force_n["A"] == 12.5 and math.isnan(back.max_force_n["B"])
    back.max_force_n["B"] = res.max_force_n["B"] = 0.0  # NaN != NaN
    assert back == res


def test_an_error_row_is_a_failed_episode_the_bench_row_counts():
    spec = episode_spec(example_cell(), 3, "rrrl")
    ok = MachineTendingResult(
        True, {"insert A": True}, {"insert A": ""}, True, "", {"A": 9.0}, {"A": (0, 0)}, 30.0, 2
    )
    err = result_of({"key": spec["key"], "error": "failed 3 time(s); last: boom"}, spec)
    assert not err.success and err.seed == 3
    assert err.reason == "trial error: failed 3 time(s); last: boom"
    row = bench_row([ok, err], "rrrl")
    assert (row["successes"], row["trials"], row["max_force_n"]) == (1, 2, 9.0)
    assert row["steps"] == {"insert A": 1}

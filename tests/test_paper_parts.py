"""Generated parts of results.md: a part is replaced in place, and a full paper rewrite carries the parts that
have their own commands (text and json values), on hand-made texts."""

from __future__ import annotations

from mpc_mass.paper.parts import carry_parts, markers, part_of, with_part, without_parts
from mpc_mass.paper.results import parse_results_json

BASE = """# Results

## Tables

| a |

## All numbers

```json
{
 "fixed_m_u_max_kg": {value}
}
```
"""


def test_a_full_rewrite_keeps_the_moving_and_latency_parts_and_their_values():
    old = with_part(BASE.replace("{value}", "2.5"), "moving", "## Moving\n\nM\n", {"moving_a_task_time_s": 7.5},
                    ("moving_",))
    old = with_part(old, "latency", "## Latency\n\nL\n", {"latency_a_0ms_margin_off_stalled": 0}, ("latency_",))
    new = BASE.replace("{value}", "2.6")  # the comparison rerun: a new number, no parts
    carried = carry_parts(old, new)
    assert part_of(carried, "moving") == "## Moving\n\nM" and part_of(carried, "latency") == "## Latency\n\nL"
    assert parse_results_json(carried) == {"fixed_m_u_max_kg": 2.6, "moving_a_task_time_s": 7.5,
                                           "latency_a_0ms_margin_off_stalled": 0}
    assert carried.index(markers("moving")[1]) < carried.index("## All numbers")


def test_rewriting_a_part_drops_its_old_values_and_keeps_the_others():
    text = with_part(BASE.replace("{value}", "2.5"), "moving", "X", {"moving_a_s": 1.0, "moving_b_s": 2.0},
                     ("moving_",))
    text = with_part(text, "moving", "Y", {"moving_a_s": 3.0}, ("moving_",))
    assert parse_results_json(text) == {"fixed_m_u_max_kg": 2.5, "moving_a_s": 3.0}
    assert part_of(text, "moving") == "Y" and text.count(markers("moving")[0]) == 1


def test_without_parts_gives_back_the_comparison_text():
    base = BASE.replace("{value}", "2.5")
    text = with_part(with_part(base, "moving", "M", {"moving_x_s": 1.0}, ("moving_",)), "sweeps", "S", {}, ("sweep_",))
    stripped = without_parts(text)
    assert "M" not in stripped.replace("## All numbers", "") and markers("sweeps")[0] not in stripped
    assert stripped.replace("\n", "") .startswith(base.split("## All numbers")[0].replace("\n", ""))

"""`mpc-mass bench counts`: the probe's pieces in the dump order the parser reads, the per-unit arithmetic, and the
counting method itself on this machine (callgrind's dumps at `os.getppid()`: linear in the work, repeatable)."""

import os
import shutil
import subprocess
import sys
import textwrap

import pytest

from mpc_mass.bench import counts as bench_counts
from mpc_mass.bench.counts import PIECES, dump_totals, per_unit


def test_per_unit_and_dump_totals_by_hand():
    assert per_unit((1_000, 5_000), (50, 250)) == 20.0  # (5000 - 1000) / 200
    assert dump_totals("events: Ir\nsummary: 123\ntotals: 123\n") == 123
    with pytest.raises(ValueError, match="increase"):
        per_unit((1, 2), (250, 50))
    with pytest.raises(ValueError, match="totals"):
        dump_totals("events: Ir\n")


def test_without_valgrind_the_command_says_how_to_get_it(monkeypatch, capsys):
    from mpc_mass.cli import main

    monkeypatch.setattr(shutil, "which", lambda name: None)
    assert main(["bench", "counts", "--scenarios", "paper-circle"]) == 2
    assert "apt-get install valgrind" in capsys.readouterr().err


def test_probe_does_each_piece_at_each_length_between_markers(monkeypatch):
    """Dump k + 1 is what ran between markers k and k + 1: the parser pairs dumps 2, 3 with the first piece at the
    two lengths, and so on; the probe must run the pieces in that order, one per marker interval."""
    import mpc_mass.bench as bench
    import mpc_mass.episode.simulate as simulate

    events = []
    monkeypatch.setattr(os, "getppid", lambda: events.append("marker"))
    monkeypatch.setattr(simulate, "run_episode",
                        lambda sc, *a, **k: events.append(("tick", round(sc.duration_s * 1e3))))
    monkeypatch.setattr(bench, "bare_dynamics_calls", lambda robot, qs: events.append(("bare", len(qs))))
    monkeypatch.setattr(bench, "floor_calls", lambda robot, states, bodies: events.append(("floor", len(states))))
    bench_counts._probe("paper-circle", "fixed", (3, 7))
    warm = [(piece, bench_counts._WARM) for piece in PIECES]
    counted = [[("marker"), (piece, n)] for piece in PIECES for n in (3, 7)]
    assert events == warm + [e for pair in counted for e in pair] + ["marker"]


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed")
def test_callgrind_dumps_count_the_work_between_markers(tmp_path):
    """The method's assumptions, checked with callgrind on a plain loop: the piece twice as long counts about twice
    the instructions (the difference of two lengths is the work), and a second process counts the same to 1 %."""
    script = tmp_path / "work.py"
    script.write_text(textwrap.dedent("""
        import os
        def work(n):
            x = 0.0
            for i in range(n):
                x += (i % 7) * 0.5
            return x
        work(100)
        for n in (20000, 40000):
            os.getppid()
            work(n)
        os.getppid()
    """))

    def counts(name):
        out = tmp_path / name
        subprocess.run(["valgrind", "--tool=callgrind", "--dump-before=getppid", f"--callgrind-out-file={out}",
                        sys.executable, str(script)], check=True, capture_output=True)
        return [dump_totals((tmp_path / f"{name}.{k}").read_text()) for k in (2, 3)]

    first, second = counts("a"), counts("b")
    assert first[1] == pytest.approx(2 * first[0], rel=0.02)
    assert per_unit(tuple(first), (20000, 40000)) == pytest.approx(per_unit(tuple(second), (20000, 40000)), rel=0.01)

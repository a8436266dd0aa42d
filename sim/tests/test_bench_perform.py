"""The performed-dance bench's song sets, goals and table, without running a dance."""

import json

import pytest

from sim import bench_perform as B


def test_the_generated_set_is_four_tuning_songs_eight_held_out_and_the_demo():
    songs = B.SETS["generated"]
    by_split = {s: [x.name for x in songs if x.split == s] for s in ("tuning", "held-out", "demo")}
    assert by_split == {"tuning": ["t1", "t2", "t3", "t4"],
                        "held-out": [f"h{k}" for k in range(1, 9)], "demo": ["demo"]}
    seeds = [s.seed for s in songs if s.seed is not None]
    assert seeds == [301, 302, 303, 304, *range(401, 409)]
    feels = {s.name: (s.style["feel"], s.style["bpm"]) for s in songs if s.seed is not None}
    assert feels["t2"] == ("four-on-floor", 126) and feels["h8"] == ("four-on-floor", 168)
    assert feels["h2"] == ("funk", 95) and feels["t4"] == ("rock", 160)
    assert all(s.style["duration_s"] == 40 for s in songs if s.seed is not None)


def test_only_h5_ramps_and_its_style_says_so_as_make_song_reads_it():
    ramps = {s.name: s.style["tempo"] for s in B.SETS["generated"] if "tempo" in s.style}
    assert ramps == {"h5": {"kind": "ramp", "to_bpm": 130}}
    h5 = next(s for s in B.SETS["generated"] if s.name == "h5")
    assert h5.label == "h5 funk 122→130"
    cmd = B.make_song_command(h5, B.REPO / "x.wav", "make_song")
    assert cmd[:4] == ["make_song", str(B.REPO / "x.wav"), "--seed", "405"]
    assert json.loads(cmd[cmd.index("--style") + 1]) == h5.style


def test_select_takes_a_split_or_names_and_says_what_it_does_not_know():
    assert [s.name for s in B.select("generated", "tuning", None)] == ["t1", "t2", "t3", "t4"]
    assert [s.name for s in B.select("generated", None, "h5,t1")] == ["t1", "h5"]
    assert [s.name for s in B.select("bench", None, None)] == ["150-7", "120-4"]
    with pytest.raises(ValueError, match="no split"):
        B.select("generated", "bench", None)
    with pytest.raises(ValueError, match="h9 not in set generated"):
        B.select("generated", None, "h9")
    with pytest.raises(ValueError, match="--set"):
        B.select("nope", None, None)


def perf(on, off, offset):
    return {"bas_on_beat": on, "bas_half_beat_off": off, "bas_ratio": None if not on or not off else on / off,
            "median_offset_ms": offset, "accents_per_beat": 1.1, "phase_histogram": [5, 0, 0, 0, 1, 0, 0, 2]}


def test_goals_are_bas_ratio_and_offset():
    assert B.goals(perf(0.60, 0.10, -20.0)) == []
    assert B.goals(perf(0.54, 0.10, 0.0)) == ["BAS"]
    assert B.goals(perf(0.60, 0.40, 25.0)) == ["ratio", "offset"]
    assert B.goals(perf(None, None, None)) == ["BAS", "ratio", "offset"]


def test_a_row_has_every_column_and_its_verdict():
    plan = {"matched_beats": 75, "song_beats": 80, "tempo_bpm": 126.2, "elapsed_s": 12.34}
    row = B.table_row("t2 four-on-the-floor 126", "salsa", perf(0.63, 0.07, 21.0), plan, False)
    assert row == ("| t2 four-on-the-floor 126 | salsa | 0.63 | 0.07 | 9.00 | +21 ms | 1.10 | [5, 0, 0, 0, 1, 0, 0, 2] "
                   "| 75/80 | 126 | 12.3 | no | not met (offset +21 ms) |")
    header_cols = B.HEADER.splitlines()[0].count("|")
    assert row.count("|") == header_cols
    met = B.table_row("demo", "shipped", perf(0.78, 0.13, -5.0), plan, True)
    short = B.table_row("h2", "salsa", perf(0.548, 0.15, -3.0), plan, False)
    assert "| 0.55 |" in short and short.endswith("| not met (BAS 0.548) |")
    assert met.endswith("| −5 ms | 1.10 | [5, 0, 0, 0, 1, 0, 0, 2] | 75/80 | 126 | 12.3 | yes | met (fell) |")


def test_the_summary_counts_each_split_on_its_own():
    rows = [
        {"song": "t1", "split": "tuning", "library": "shipped", "performance": perf(0.7, 0.1, 0.0), "fell": False},
        {"song": "t1", "split": "tuning", "library": "salsa", "performance": perf(0.45, 0.14, 2.0), "fell": True},
        {"song": "h1", "split": "held-out", "library": "shipped", "performance": perf(0.66, 0.09, 31.0),
         "fell": False, "goals_outside": 0},
    ]
    lines = B.summary_lines(rows)
    assert lines == [
        "tuning: 1 of 2 rows met (salsa 0 of 1, shipped 1 of 1); not met: t1 × salsa (BAS); fell: t1 × salsa; "
        "goals outside the limits: none.",
        "held-out: 0 of 1 rows met (shipped 0 of 1); not met: h1 × shipped (offset); fell: none; "
        "goals outside the limits: none.",
    ]


def test_print_shows_a_saved_run_again(tmp_path, capsys):
    plan = {"matched_beats": 60, "song_beats": 60, "tempo_bpm": 95.0, "elapsed_s": 1.9}
    saved = [{"song": "h2", "label": "h2 funk 95", "split": "held-out", "library": "salsa",
              "performance": perf(0.548, 0.15, -3.0), "plan_metrics": plan, "fell": False}]
    f = tmp_path / "bench-perform.json"
    f.write_text(json.dumps(saved))
    assert B.main(["--print", str(f)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == B.HEADER.splitlines()[0]
    assert out[2].startswith("| h2 funk 95 | salsa | 0.55 | 0.15 |")
    assert out[-1].startswith("held-out: 0 of 1 rows met (salsa 0 of 1); not met: h2 × salsa (BAS)")

"""Progress off a terminal: a line every few wall seconds, how far, how fast, how long left."""

import io

from disomp_mav.progress import Progress


def test_off_a_terminal_a_line_every_few_seconds_says_how_far_how_fast_and_how_long_left():
    now = [100.0]
    out = io.StringIO()
    p = Progress(500, "paper/disomp SITL", step_s=8.0, file=out, every_s=5.0, clock=lambda: now[0])
    for k in range(1, 501):
        now[0] = 100.0 + k / 20           # 20 steps a wall second
        p.update_to(k, "coverage 3.0%" if k >= 200 else None)
    p.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 5                 # at 5, 10, 15, 20 and 25 s
    assert lines[0] == "paper/disomp SITL: 100/500 steps (20%), 800 s simulated, x160, about 20 s left"
    assert lines[3] == "paper/disomp SITL: 400/500 steps (80%), 3200 s simulated, x160, about 5 s left, coverage 3.0%"
    assert lines[4] == "paper/disomp SITL: 500/500 steps (100%), 4000 s simulated, x160, coverage 3.0%"


def test_a_count_of_runs_has_no_simulated_time_and_never_goes_back():
    now = [0.0]
    out = io.StringIO()
    p = Progress(10, "benchmark", unit="run", file=out, every_s=1.0, clock=lambda: now[0])
    for n in (3, 2, 12):
        now[0] += 1.0
        p.update_to(n)
    assert out.getvalue().splitlines() == ["benchmark: 3/10 runs (30%), about 2 s left",
                                           "benchmark: 3/10 runs (30%), about 5 s left", "benchmark: 10/10 runs (100%)"]

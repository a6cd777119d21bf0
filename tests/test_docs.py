"""The README and docs/ say what the code does: the README's first screen holds the two
commands, its first steps run as written (with fewer steps), every ``disomp`` command shown in
a page is one the command line takes, every link resolves, and the recipe for reading our
tlogs with pymavlink's ``mavlogdump.py`` works as written."""

from __future__ import annotations

import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from sim_bridge.cli import main, parse_args

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
PAGE_IDS = [str(p.relative_to(ROOT)) for p in PAGES]


def code_lines(text: str) -> list[tuple[int, str]]:
    """The lines of a page's code blocks (indented, or fenced except ```text), a line
    continued with a backslash joined to the next, each with its line number."""
    out, fence, prev_blank, in_block, cont = [], None, True, False, None
    for n, line in enumerate(text.split("\n"), 1):
        if line.startswith("```"):
            fence = None if fence is not None else line[3:].strip()
            continue
        code = None
        if fence is not None:
            code = line if fence != "text" else None
        elif line.startswith("    ") and line.strip() and (prev_blank or in_block):
            in_block, code = True, line[4:]
        elif line.strip():
            in_block = False
        prev_blank = not line.strip()
        if code is None:
            continue
        code = code.strip()
        if cont is not None:
            code, n = f"{cont[1]} {code}", cont[0]
            cont = None
        if code.endswith("\\"):
            cont = (n, code[:-1].rstrip())
            continue
        out.append((n, code))
    return out


def disomp_commands(text: str) -> list[tuple[int, str]]:
    """Every ``disomp ...`` command of a page's code blocks (after a ``... &&``), its
    comment cut off."""
    found = []
    for n, code in code_lines(text):
        m = re.search(r"(?:^|&& )(disomp \S.*)$", code)
        if m:
            found.append((n, re.split(r"\s+#\s", m.group(1))[0].strip()))
    return found


def test_the_readmes_first_screen_holds_the_two_commands():
    first = (ROOT / "README.md").read_text().split("\n")[:60]
    assert "    pip install -e . && disomp sitl --scenario paper --steps 500 --out runs/paper" in first
    command = '    pip install -e ".[test]" && python -m pytest -q -n 2 --dist loadfile -m "not serial" tests && python -m pytest -q -m serial tests'
    assert command in first
    ci = (ROOT / ".ci" / "run").read_text()   # what CI runs is that command: the two runs, in that order
    assert re.search(r'run -n 2 --dist loadfile -m "not serial".*\nrun -m serial', ci, re.S)
    assert "python3 -m pytest -q" in ci


@pytest.mark.parametrize("page", PAGES, ids=PAGE_IDS)
def test_every_command_a_page_shows_is_one_the_command_line_takes(page, tmp_path, monkeypatch):
    # the planner docs/planners.md writes, on the path as that page says to put it
    code = re.search(r"```python\n(.*?)```", (ROOT / "docs" / "planners.md").read_text(), re.S).group(1)
    (tmp_path / "least_seen.py").write_text(code)
    monkeypatch.syspath_prepend(str(tmp_path))
    commands = disomp_commands(page.read_text())
    for n, cmd in commands:
        try:
            parse_args(shlex.split(cmd)[1:])
        except SystemExit as e:
            pytest.fail(f"{page.name}:{n}: `{cmd}` is refused (status {e.code})")


def test_the_pages_show_commands():
    """The check above reads commands where there are some (a page of none passes it)."""
    counts = {str(p.relative_to(ROOT)): len(disomp_commands(p.read_text())) for p in PAGES}
    assert counts["README.md"] >= 10 and counts["docs/sitl.md"] >= 3 and counts["docs/export.md"] >= 5, counts


def _anchors(page: Path) -> set[str]:
    """GitHub's anchors of a page's headings."""
    out = set()
    for line in page.read_text().split("\n"):
        if line.startswith("#"):
            title = line.lstrip("#").strip().lower()
            out.add(re.sub(r"[^\w\- ]", "", title).replace(" ", "-"))
    return out


@pytest.mark.parametrize("page", PAGES, ids=PAGE_IDS)
def test_every_link_resolves(page):
    text = page.read_text()
    links = re.findall(r"\]\(([^)\s]+)\)", text)
    for target in links:
        if re.match(r"[a-z]+://|mailto:", target):
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        assert dest.exists(), f"{page.name}: link to {target}: no such file"
        assert ROOT in dest.parents or dest == ROOT, f"{page.name}: link to {target} leaves the project"
        if anchor and dest.suffix == ".md":
            assert anchor in _anchors(dest), f"{page.name}: link to {target}: no such heading"


def test_every_page_of_docs_is_in_its_index():
    index = (ROOT / "docs" / "README.md").read_text()
    linked = set(re.findall(r"\]\(([^)#\s]+)", index))
    assert {p.name for p in (ROOT / "docs").glob("*.md")} - {"README.md"} <= linked


def _short(argv: list[str]) -> list[str]:
    """A command of the first steps with fewer steps and seeds: the same command, quicker."""
    out = list(argv)
    for i, a in enumerate(out[:-1]):
        if a == "--steps":
            out[i + 1] = str(min(int(out[i + 1]), 6))
        elif a == "--seeds":
            out[i + 1] = "0-1"
    return out


def test_the_first_steps_run_as_written(tmp_path, capsys):
    """...and the roll limit is said in the same words by every command that flies or exports
    at the same speed."""
    from disomp_mav.turn import roll_limit_line

    from sim_bridge.arduplane import free_udp_port

    text = (ROOT / "README.md").read_text()
    steps = text[text.index("## First steps"):]
    steps = steps[:steps.index("\n## ", 5)] if "\n## " in steps[5:] else steps
    commands = [shlex.split(c) for _, c in disomp_commands(steps)]
    assert [c[1] for c in commands] == ["sitl", "run", "plan", "export", "analyze", "campaign", "vehicle", "upload", "fly"]
    port = str(free_udp_port())
    vehicle, said = None, {}
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        for argv in commands:
            argv = [a.replace("14551", port) for a in _short(argv)]
            if argv[1] == "vehicle":   # "in a second terminal": a process of its own
                with (tmp_path / "vehicle.log").open("w") as log:
                    vehicle = subprocess.Popen([sys.executable, "-m", "sim_bridge.cli", *argv[1:]],
                                               stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT)
                continue
            assert main(argv[1:]) == 0, " ".join(argv)
            said[argv[1]] = capsys.readouterr().out
    finally:
        os.chdir(cwd)
        if vehicle is not None:
            vehicle.send_signal(signal.SIGINT)   # the Ctrl-C that stops it
            assert vehicle.wait(10) in (0, 130, -signal.SIGINT)
    assert (tmp_path / "runs" / "paper" / "summary.json").exists() and (tmp_path / "uav1.plan").exists()
    assert (tmp_path / "runs" / "fly" / "summary.json").exists()
    assert (tmp_path / "runs" / "campaign" / "runs.parquet").exists()
    assert (tmp_path / "runs" / "paper" / "analysis" / "report.json").exists()
    line = roll_limit_line(200.0, 45.0, 25.0)
    assert line.startswith("ROLL_LIMIT_DEG 12.3 at 25 m/s") and line in said["export"] and line in said["fly"]
    assert "(limit 12.3)" in said["sitl"]


def test_the_roll_limits_the_sitl_page_gives_are_the_codes():
    from disomp_mav.turn import bank_limit_for_turn

    row = next(line for line in (ROOT / "docs" / "sitl.md").read_text().split("\n") if line.startswith("| ROLL_LIMIT_DEG"))
    assert re.findall(r"\| ([\d.]+) deg", row) == [f"{bank_limit_for_turn(200, 45, v):.1f}" for v in (25.0, 50.0)]


def _pymavlink_copy(dest: Path) -> Path:
    """pymavlink as a folder of its own under ``dest`` (its generator and dialect folders
    real, every other file a link to the installed one), so that the recipe's ``cp`` and the
    module pymavlink generates change the copy only."""
    import pymavlink

    src = Path(pymavlink.__file__).resolve().parent
    top = dest / "pymavlink"
    for path in src.rglob("*"):
        rel = path.relative_to(src)
        if "__pycache__" in rel.parts or path.is_dir():
            continue
        out = top / rel
        out.parent.mkdir(parents=True, exist_ok=True)
        if rel.parts[0] == "generator":
            shutil.copy(path, out)
        else:
            out.symlink_to(path)
    return top


def test_mavlogdump_reads_our_dialect_as_the_logs_page_says(tmp_path):
    script = Path(sysconfig.get_path("scripts")) / "mavlogdump.py"
    if not script.exists():
        pytest.skip(f"pymavlink's mavlogdump.py is not installed beside this interpreter ({script.parent})")
    text = (ROOT / "docs" / "logs.md").read_text()
    recipe = [c for _, c in code_lines(text[text.index("## Reading our tlogs with pymavlink"):])]
    assert recipe[0].startswith("cp disomp_mav/dialect/disomp.xml ") and recipe[0].endswith('/dialects/v20/"')
    assert recipe[1].startswith("MAVLINK20=1 mavlogdump.py --dialect disomp --types DISOMP_STEP_INTENT ")
    assert main(["sitl", "--steps", "3", "--quiet", "--no-plot", "--out", str(tmp_path / "runs" / "paper")]) == 0
    top = _pymavlink_copy(tmp_path / "site")
    shutil.copy(ROOT / "disomp_mav" / "dialect" / "disomp.xml", top / "dialects" / "v20")   # the recipe's cp
    env = {**os.environ, "PYTHONPATH": str(tmp_path / "site"), "MAVLINK20": "1"}
    tlog = str(tmp_path / "runs" / "paper" / "tlogs" / "merged.tlog")
    got = subprocess.run([sys.executable, str(script), "--dialect", "disomp", "--types", "DISOMP_STEP_INTENT", tlog],
                         capture_output=True, text=True, env=env, timeout=120)
    assert got.returncode == 0, got.stderr
    intents = [line for line in got.stdout.splitlines() if "DISOMP_STEP_INTENT {" in line]
    assert len(intents) >= 6 and "course_deg" in intents[0]   # 3 steps, 2 UAVs
    assert (top / "dialects" / "v20" / "disomp.py").exists()   # generated into the copy
    plain = subprocess.run([sys.executable, str(script), tlog], capture_output=True, text=True, timeout=120,
                           env={**os.environ, "PYTHONPATH": str(tmp_path / "site")})
    assert "GLOBAL_POSITION_INT" in plain.stdout and "DISOMP_" not in plain.stdout

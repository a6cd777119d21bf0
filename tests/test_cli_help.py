"""``disomp CMD --help``: a description, every option explained with its default and range,
and examples that parse as written."""

import argparse
import re
import shlex

import pytest

from sim_bridge.cli import EXAMPLES, _parser, main, parse_args

_SUB = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction))
COMMANDS = sorted(_SUB.choices)


@pytest.mark.parametrize("name", COMMANDS)
def test_every_command_says_what_it_does_and_how_to_call_it(name, capsys):
    assert main([name, "--help"]) == 0
    text = capsys.readouterr().out
    description = text.split("\n\n")[1].strip()
    assert description and description[0].isupper() and description.endswith("."), description
    assert "examples:" in text
    examples = EXAMPLES[name]
    assert examples and all(f"  {e}" in text for e in examples)
    for e in examples:
        argv = shlex.split(e)
        assert argv[:2] == ["disomp", name]
        parse_args(argv[1:])  # as written: no refusal (SystemExit 2)


@pytest.mark.parametrize("name", COMMANDS)
def test_every_option_is_explained_with_its_default(name):
    for a in _SUB.choices[name]._actions:
        if isinstance(a, argparse._HelpAction):
            continue
        words = re.sub(r"\s*\[[^\]]*\]$", "", a.help or "").strip()   # beyond the range its type adds
        assert words, f"disomp {name} {'/'.join(a.option_strings) or a.dest}: no help"
        if a.option_strings and not any(a.default is v for v in (None, False, argparse.SUPPRESS)):
            shown = _SUB.choices[name].formatter_class("x")._get_help_string(a)
            assert "default" in shown, f"disomp {name} {a.option_strings[0]}: its default {a.default!r} is not said"


def test_a_default_is_said_once_and_a_flag_has_none(capsys):
    assert main(["run", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "--out OUT output folder (default: runs/latest)" in text
    assert "--seed SEED the random seed: the same seed, the same run [>= 0] (default: 0)" in text
    assert "--no-plot skip mission.png --quiet" in text   # a flag: no "(default: False)"
    assert text.count("(default: runs/latest)") == 1

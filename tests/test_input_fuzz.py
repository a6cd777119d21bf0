"""Fuzzing what users type and write with Hypothesis: scenario files, router configs and the
command line. No exception may escape; a refusal is one line that names the file or flag;
and what is accepted works: the simulator flies an accepted scenario, the router routes
through an accepted config, and every number an accepted command line holds is finite."""

import argparse
import copy
import dataclasses
import math
import warnings

import pytest
import tomli_w
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as M

from disomp_mav import scenario as S
from disomp_mav.kinematic import simulate
from sim_bridge import cli
from sim_bridge.drivers import ConfigError, load_config
from sim_bridge.linkmodel import LinkModel, LinkSettings
from sim_bridge.router import Router

FUZZ = settings(max_examples=600, deadline=None, suppress_health_check=list(HealthCheck))

HOSTILE_NUMBERS = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, -1.0, 1e-300, 1e300, 1e12, 0.5, 1.0, 179.9, 180.0,
                     0, -1, 250, 251, 65536, 10**6, 10**7, 2**63 - 1]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-2**63, 2**63 - 1),
)
WRONG_TYPES = st.one_of(st.text(max_size=10), st.booleans(), st.lists(st.integers(), max_size=3),
                        st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))
HOSTILE = st.one_of(HOSTILE_NUMBERS, HOSTILE_NUMBERS, WRONG_TYPES)
ODD_KEYS = st.one_of(st.text(min_size=1, max_size=6), st.sampled_from(["new\nline", "x" * 300, "bogus"]))


def _in_range(f: dataclasses.Field):
    """Values its field admits, the bounds included: extreme but valid input."""
    m = f.metadata
    if m.get("choices"):
        return st.sampled_from(m["choices"])
    lo = -1e6 if m.get("lo") is None else m["lo"]
    hi = 1e6 if m.get("hi") is None else m["hi"]
    if "int" in str(f.type):
        return st.one_of(st.sampled_from([int(lo), int(hi)]), st.integers(int(lo), int(hi)))
    if "bool" in str(f.type):
        return st.booleans()
    return st.one_of(st.sampled_from([float(lo), float(hi)]),
                     st.floats(float(lo), float(hi), exclude_min=bool(m.get("lo_open"))))


def _value(f: dataclasses.Field):
    return st.one_of(_in_range(f), _in_range(f), HOSTILE)


def _one_line(message: str, names: str) -> None:
    assert "\n" not in message and message.startswith(names), message
    assert len(message) < 400, message


# ---------------------------------------------------------------------- scenarios

SMALL = {
    "name": "small", "steps": 20,
    "area": {"width_m": 4000.0, "height_m": 4000.0, "cell_m": 40.0},
    "uav": [{"id": 1, "x_m": 500.0, "y_m": 500.0}, {"id": 2, "x_m": 3500.0, "y_m": 3500.0, "join_step": 2}],
    "target": [{"id": 1, "x_m": 1000.0, "y_m": 1200.0, "value": 10.0},
               {"id": 2, "x_m": 3000.0, "y_m": 800.0, "motion": "random", "heading_deg": 90.0}],
    "threat": [{"id": 1, "x_m": 2000.0, "y_m": 2000.0, "radius_m": 500.0}],
    "event": [{"step": 10, "uav": 2, "kind": "lost"}],
    "rally": [{"id": 1, "x_m": 100.0, "y_m": 100.0}],
}
TABLE_FIELDS = [(t, f) for t, c in S._TABLES.items() for f in dataclasses.fields(c)]
ARRAY_FIELDS = [(t, f) for t, c in S._ARRAYS.items() for f in dataclasses.fields(c)]


@st.composite
def scenario_data(draw):
    d = copy.deepcopy(SMALL)
    for _ in range(draw(st.integers(1, 6))):
        k = draw(st.integers(0, 9))
        if k < 5:
            table, f = draw(st.sampled_from(TABLE_FIELDS))
            d[table] = {**d.get(table, {}), f.name: draw(_value(f))}
        elif k < 8:
            table, f = draw(st.sampled_from(ARRAY_FIELDS))
            d[table][draw(st.integers(0, len(d[table]) - 1))][f.name] = draw(_value(f))
        elif k == 8:
            key = draw(st.sampled_from(["steps", "name", "base"]))
            d[key] = draw(st.one_of(HOSTILE, st.sampled_from(["paper", "random-3", "random-99999999999", "a\nb"])))
        else:
            d.setdefault(draw(st.sampled_from(["area", "comm", "aco", "new\nline"])), {})[draw(ODD_KEYS)] = 1
    return d


@FUZZ
@given(data=scenario_data())
def test_a_scenario_file_is_refused_in_one_line_or_flies(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("scenario") / "s.toml"
    path.write_text(tomli_w.dumps(data))
    try:
        sc = S.load_scenario(path)
    except S.ScenarioError as exc:
        event("refused")
        _one_line(str(exc), f"{path}: ")
        return
    event("accepted")
    for table, cls in [("", S.Scenario), *S._TABLES.items()]:
        obj = getattr(sc, table) if table else sc
        for f in dataclasses.fields(cls):
            v = getattr(obj, f.name)
            if isinstance(v, float):
                assert not math.isnan(v), (table, f.name)
                if not f.metadata["inf_ok"]:
                    assert math.isfinite(v), (table, f.name, v)
                S.check_field(v, f.metadata, f"{table}.{f.name}")  # within its documented range
    if sc.area.nx * sc.area.ny > 200_000:
        return  # accepted within the memory budget, too large to fly here
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an overflow or a 0/0 on the way is a failure too
        run = simulate(sc, steps=5)
    assert all(math.isfinite(v) for v in run.summary.values() if isinstance(v, float)), run.summary


# ---------------------------------------------------------------------- router configs

SETTING_FIELDS = list(dataclasses.fields(LinkSettings))


@st.composite
def settings_table(draw):
    return {f.name: draw(_value(f)) for f in draw(st.lists(st.sampled_from(SETTING_FIELDS), max_size=4, unique=True))}


@st.composite
def router_data(draw):
    """A valid config with up to four settings drawn within or beyond their ranges, then up
    to three hostile changes (a key's value, an unknown key, a wrong top-level value)."""
    d = {"seed": draw(st.integers(0, 2**63 - 1)), "uav": draw(settings_table()), "ground": draw(settings_table()),
         "endpoint": []}
    for i in range(draw(st.integers(0, 3))):
        e = {"name": f"e{i}", "url": draw(st.sampled_from([f"udpin:127.0.0.1:{14600 + i}", "udpout:127.0.0.1:0",
                                                          "tcpin:0.0.0.0:5760"]))}
        if draw(st.booleans()):
            e.update(kind="onboard", owner=draw(st.integers(1, 250)))
        if draw(st.booleans()):
            e["settings"] = draw(settings_table())
        d["endpoint"].append(e)
    for _ in range(draw(st.integers(0, 3))):
        k = draw(st.integers(0, 3))
        eps = [e for e in d["endpoint"] if isinstance(e, dict)] if isinstance(d["endpoint"], list) else []
        if k == 0 and eps:
            e = draw(st.sampled_from(eps))
            e[draw(st.sampled_from(["name", "url", "kind", "owner", "settings", "send_only", "addressed_only",
                                    "allow_msgids_out", "also_msgids_out"]))] = draw(st.one_of(
                HOSTILE, st.lists(st.integers(-1, 1 << 25), max_size=3),
                st.sampled_from(["tcp:host:99999", "udpin:\x00:1", "udpin:a\nb:1", "../../x", "onboard", "e0"])))
        elif k == 1:
            target = draw(st.sampled_from(["top", "uav", *(["endpoint"] if eps else [])]))
            where = d if target == "top" else d["uav"] if target == "uav" else draw(st.sampled_from(eps))
            if not isinstance(where, dict):
                continue
            where[draw(ODD_KEYS)] = 1
        else:
            d[draw(st.sampled_from(["seed", "tlog_dir", "endpoint", "uav", "ground"]))] = draw(HOSTILE)
    return d


def _hb(sysid: int) -> bytes:
    m = M.MAVLink(None, srcSystem=sysid, srcComponent=1)
    return m.heartbeat_encode(1, 3, 0, 0, 0).pack(m)


def _pos(sysid: int, north_m: float) -> bytes:
    m = M.MAVLink(None, srcSystem=sysid, srcComponent=1)
    return m.global_position_int_encode(0, int(-35.36e7 + north_m * 90), int(149.16e7), 0, 0, 0, 0, 0, 0).pack(m)


@FUZZ
@given(data=router_data())
def test_a_router_config_is_refused_in_one_line_or_routes(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("router") / "r.toml"
    try:
        path.write_text(tomli_w.dumps(data))
    except (TypeError, ValueError):
        return  # not expressible in TOML (a list of mixed tables and numbers): no file to load
    try:
        cfg = load_config(path)
    except ConfigError as exc:
        event("refused")
        _one_line(str(exc), f"{path}: ")
        return
    event("accepted")
    assert all(isinstance(e.name, str) and "\x00" not in e.url for e in cfg.endpoints)
    router = Router(LinkModel(cfg.uav, cfg.ground, cfg.seed))
    links = [router.add_link(e.name, e.kind, e.owner, e.settings, out=e.out) for e in cfg.endpoints]
    links += [router.add_link("uav-a", "onboard", 201), router.add_link("uav-b", "onboard", 202)]
    for k in range(20):  # each link heard, then positions moving apart, routed for 20 s of router time
        now = 1.0 * k
        for link in links:
            owner = router._links[link].owner
            router.receive(link, _pos(owner, 500.0 * k) if owner else _hb(255), now)
        router.poll(now)
    assert sum(st.rx_msgs for st in router.stats().values()) == 20 * len(links)


# ---------------------------------------------------------------------- the command line

def _subparsers():
    parser = cli._parser()
    sub = next(a for a in parser._actions if a.choices and isinstance(a.choices, dict))
    return sub.choices


COMMANDS = _subparsers()
TOKENS = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "-1", "0", "1", "1.5", "1e12", "250", "251", "", " ", "x", "\n",
                     "99999999999999999999999", "-35.36,149.16,584", "nan,0,0", "91,0,0", "1=udpout:127.0.0.1:9",
                     "0=udpout:127.0.0.1:9", "a=127.0.0.1:0", "../../x=127.0.0.1:0", "a=0", "a=nan", "a=",
                     "=1", "ROLL_LIMIT_DEG=nan", "udpin:127.0.0.1:99999", "udpout:127.0.0.1:9", "paper", "disomp,zz",
                     "é", "1_0", "-0x10"]),
    st.text(max_size=12),
)


@st.composite
def command_line(draw):
    name = draw(st.sampled_from(sorted(COMMANDS)))
    options = [a for a in COMMANDS[name]._actions if a.option_strings and "-h" not in a.option_strings]
    argv = [name]
    for action in draw(st.lists(st.sampled_from(options), max_size=6)):
        flag = draw(st.sampled_from(action.option_strings))
        if action.nargs == 0:
            argv.append(flag)
        elif draw(st.integers(0, 3)) == 0:
            argv.append(f"{flag}={draw(TOKENS)}")
        else:
            argv += [flag, draw(TOKENS)]
    if draw(st.integers(0, 5)) == 0:
        argv.insert(draw(st.integers(1, len(argv))), draw(TOKENS))  # a stray word
    return argv


def _numbers_in(value):
    if isinstance(value, float):
        yield value
    elif isinstance(value, (list, tuple)):
        for v in value:
            yield from _numbers_in(v)


@FUZZ
@given(argv=command_line())
def test_the_command_line_is_refused_in_one_line_or_holds_only_finite_numbers(argv, capsys):
    if any(tok.startswith("--h") and "--help".startswith(tok.split("=")[0]) for tok in argv):
        return  # --help and its abbreviations print the usage
    try:
        args = cli.parse_args(argv)
    except SystemExit as exc:
        event("refused")
        err = capsys.readouterr().err
        assert exc.code == 2, (argv, err)
        lines = err.splitlines()
        assert len(lines) == 1 and lines[0].startswith("disomp"), (argv, err)
        assert "Traceback" not in err
        return
    event("accepted")
    for name, value in vars(args).items():
        for v in _numbers_in(value):
            assert math.isfinite(v), (argv, name, v)


@pytest.mark.parametrize("argv", [
    ["world", "--uav-link", "1=garbage"], ["world", "--uav-link", "0=udpout:127.0.0.1:9"],
    ["vehicle", "--start-s", "nan"], ["vehicle", "--wall-origin", "nan"], ["router", "--seed", "-1"],
    ["router", "--onboard", "a"], ["vehicle", "--home", "-35.36,149.16,1e9"], ["campaign", "--planners", ","],
])
def test_flags_that_once_got_through_are_refused_in_one_line(argv, capsys):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"disomp {argv[0]}: error: argument {argv[1]}"), err


def test_every_number_a_command_takes_is_checked_and_its_range_is_in_the_help():
    for name, parser in COMMANDS.items():
        helptext = " ".join(parser.format_help().split())
        for action in parser._actions:
            assert action.type not in (float, int), f"disomp {name} {action.option_strings}: an unchecked number"
            admits = getattr(action.type, "admits", None)
            if admits and action.help is not argparse.SUPPRESS:
                assert f"[{admits}]" in helptext, (name, action.option_strings)

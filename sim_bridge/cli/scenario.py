"""``disomp scenario``: list the built-ins, print one as TOML, or document the fields."""

from __future__ import annotations

import sys

from disomp_mav.scenario import BUILTIN_NAMES, GENERATED_PREFIX, fields_table, load_scenario, scenario_to_toml


def add_parser(sub) -> None:
    p = sub.add_parser("scenario", help="list built-ins, print one as TOML, or document the fields")
    p.add_argument("name", nargs="?", help="built-in name or TOML file to print")
    p.add_argument("--fields", action="store_true", help="print the table of every field")
    p.set_defaults(func=main)


def main(args) -> int:
    if args.fields:
        sys.stdout.write(fields_table())
    elif args.name is None:
        print("\n".join(BUILTIN_NAMES))
        print(f"{GENERATED_PREFIX}N  (N = 0, 1, 2, ...: a generated cast, see docs/scenario.md)")
    else:
        sys.stdout.write(scenario_to_toml(load_scenario(args.name)))
    return 0

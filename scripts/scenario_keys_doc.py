"""Write ``docs/scenario-keys.md`` from the declared scenario schema (``swell.sim.scenario_keys``).

    .venv/bin/python scripts/scenario_keys_doc.py            # rewrite the file
    .venv/bin/python scripts/scenario_keys_doc.py --check    # exit 1 if it is out of date

``tests/test_scenario_schema.py`` runs the check, so the documentation cannot drift from the
loader.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from swell.sim.scenario_keys import TABLES
from swell.sim.schema import schema_markdown

DOC = Path(__file__).resolve().parents[1] / "docs" / "scenario-keys.md"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only check the file is current")
    args = parser.parse_args()
    text = schema_markdown(TABLES)
    if args.check:
        current = DOC.read_text(encoding="utf-8") if DOC.exists() else ""
        if current != text:
            print(f"{DOC} is out of date: run scripts/scenario_keys_doc.py")
            return 1
        return 0
    DOC.write_text(text, encoding="utf-8")
    print(f"wrote {DOC}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""mkdocs hooks (mkdocs.yml ``hooks:``): the scenario key reference is built from the schema.

``docs/scenario-keys.md`` is also committed, so that it reads on a repository browser and beside
the code (``scripts/scenario_keys_doc.py`` writes it; ``tests/test_scenario_schema.py`` keeps it
current), but the site never uses that copy: every build renders the page again from
``swell.sim.scenario_keys.TABLES``, the declaration the loader itself reads.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

SOURCE = Path(__file__).resolve().parents[1] / "src"
SCENARIO_KEYS_PAGE = "scenario-keys.md"


def on_config(config: Any, **kwargs: Any) -> Any:
    """Put this checkout's ``src`` first on the path, so the pages describe this code."""
    if str(SOURCE) not in sys.path:
        sys.path.insert(0, str(SOURCE))
    return config


def on_page_read_source(page: Any, config: Any, **kwargs: Any) -> str | None:
    """The scenario key page's Markdown from the schema; every other page as written."""
    if page.file.src_uri != SCENARIO_KEYS_PAGE:
        return None
    from swell.sim.scenario_keys import TABLES
    from swell.sim.schema import schema_markdown

    return schema_markdown(TABLES)

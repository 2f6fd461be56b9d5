"""mkdocs hooks (mkdocs.yml ``hooks:``): the scenario key reference is built from the schema,
and every subpackage of swell must have its API page.

``docs/scenario-keys.md`` is also committed, so that it reads on a repository browser and beside
the code (``scripts/scenario_keys_doc.py`` writes it; ``tests/test_scenario_schema.py`` keeps it
current), but the site never uses that copy: every build renders the page again from
``swell.sim.scenario_keys.TABLES``, the declaration the loader itself reads.

A subpackage (a folder of ``src/swell`` with an ``__init__.py``, ``cli`` aside) without its page
``docs/api/NAME.md`` in the navigation stops the build, so a new one cannot go undocumented.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from mkdocs.exceptions import PluginError

SOURCE = Path(__file__).resolve().parents[1] / "src"
SCENARIO_KEYS_PAGE = "scenario-keys.md"
NOT_API = {"cli"}  # the command line: documented by its --help and the pages, not the API


def _nav_pages(nav: Any) -> set[str]:
    """Every page path in mkdocs.yml's ``nav`` (nested lists of titles and paths)."""
    if isinstance(nav, str):
        return {nav}
    if isinstance(nav, dict):
        return set().union(*(_nav_pages(v) for v in nav.values()))
    if isinstance(nav, list):
        return set().union(*(_nav_pages(v) for v in nav)) if nav else set()
    return set()


def on_config(config: Any, **kwargs: Any) -> Any:
    """Put this checkout's ``src`` first on the path, so the pages describe this code; stop
    if a subpackage has no API page."""
    if str(SOURCE) not in sys.path:
        sys.path.insert(0, str(SOURCE))
    subpackages = {p.parent.name for p in (SOURCE / "swell").glob("*/__init__.py")} - NOT_API
    missing = sorted({f"api/{name}.md" for name in subpackages} - _nav_pages(config["nav"]))
    if missing:
        raise PluginError(f"swell subpackages without an API page in mkdocs.yml's nav: {missing}")
    return config


def on_page_read_source(page: Any, config: Any, **kwargs: Any) -> str | None:
    """The scenario key page's Markdown from the schema; every other page as written."""
    if page.file.src_uri != SCENARIO_KEYS_PAGE:
        return None
    from swell.sim.scenario_keys import TABLES
    from swell.sim.schema import schema_markdown

    return schema_markdown(TABLES)

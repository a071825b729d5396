"""Named Cypher queries, one per ``<name>.cypher`` file in this package.

Every query is parameterised (``$name``); query text is never built from data.
:func:`load` returns the text of a query by name::

    text = load("grasp_nodes")   # MATCH (s:Snapshot {id: $snapshot_id}) ...
"""

from __future__ import annotations

import re
from functools import lru_cache
from importlib import resources

_NAME = re.compile(r"^[a-z][a-z0-9_]*$")


@lru_cache(maxsize=None)
def names() -> tuple[str, ...]:
    """Names of every query shipped with the package, sorted."""
    return tuple(
        sorted(
            entry.name[: -len(".cypher")]
            for entry in resources.files(__name__).iterdir()
            if entry.name.endswith(".cypher")
        )
    )


@lru_cache(maxsize=None)
def load(name: str) -> str:
    """Text of the query ``name`` (the file ``<name>.cypher``), comments removed.

    Raises:
        KeyError: no query of that name; the message lists the known ones.
    """
    if not _NAME.match(name) or name not in names():
        raise KeyError(f"unknown query {name!r}; known: {', '.join(names())}")
    text = resources.files(__name__).joinpath(f"{name}.cypher").read_text(encoding="utf-8")
    lines = [line for line in text.splitlines() if not line.lstrip().startswith("//")]
    return "\n".join(lines).strip().rstrip(";").strip()

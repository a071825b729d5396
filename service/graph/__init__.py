"""The graph store: the world model, the catalog and the orders in embedded Kuzu.

:class:`GraphStore` (in :mod:`service.graph.store`) is the only code of the project
that talks to Kuzu; :mod:`service.graph.readonly` guards operator queries and
:mod:`service.graph.rows` turns world models into query parameters.
"""

from service.graph.store import DATABASE_FILE, FINISHED_STATES, GraphStore, database_path

__all__ = ["GraphStore", "database_path", "DATABASE_FILE", "FINISHED_STATES"]

"""Domain types: poses, scenes, catalog entries, the hand, world-model nodes, plans.

No I/O and no framework beyond pydantic for validated exchange formats.
"""

// Delete the given snapshot nodes, with their relations.
MATCH (s:Snapshot)
WHERE s.id IN $ids
DETACH DELETE s

// Tie an attempt to the snapshot it was planned in, when that snapshot is stored.
MATCH (a:Attempt {id: $id}), (s:Snapshot {id: $snapshot_id})
CREATE (a)-[:ATTEMPT_ON_SNAPSHOT]->(s)

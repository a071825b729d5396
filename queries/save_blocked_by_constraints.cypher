// Walls, tables and constraints in the way of rejected candidates. Columns: $src_uid
// (rejected candidates), $dst_uid (constraints or obstacles), $idx; $snapshot_ids: the
// snapshots of the batch.
MATCH (a:RejectedCandidate)
WHERE list_position(CAST($snapshot_ids AS STRING[]), a.snapshot_id) > 0
UNWIND range(1, size(CAST($src_uid AS STRING[]))) AS i
WITH a, i WHERE a.uid = CAST($src_uid AS STRING[])[i]
MATCH (b:Constraint)
WHERE list_position(CAST($snapshot_ids AS STRING[]), b.snapshot_id) > 0 AND b.uid = CAST($dst_uid AS STRING[])[i]
CREATE (a)-[:BLOCKED_BY {idx: CAST($idx AS INT64[])[i]}]->(b)

// Walls, tables and constraints in the way of rejected candidates. Columns: $src
// (index of the rejected candidate), $dst (constraint or obstacle ids), $idx.
MATCH (a:RejectedCandidate)
WHERE a.snapshot_id = $snapshot_id
UNWIND range(1, size($src)) AS i
WITH a, i WHERE a.idx = CAST($src AS INT64[])[i]
MATCH (b:Constraint)
WHERE b.snapshot_id = $snapshot_id AND b.id = CAST($dst AS STRING[])[i]
CREATE (a)-[:BLOCKED_BY {idx: CAST($idx AS INT64[])[i]}]->(b)

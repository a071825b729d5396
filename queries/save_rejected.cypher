// Rejected candidates, tied to their object, and the objects that block them.
// Columns: $uid, $idx, $object_id, $grasp_type, $reason, $blocking (ids, in order),
// $constraint_id, $detail, $blockers (1-based positions in the blocker columns);
// blocker columns: $b_dst (object ids), $b_idx (position in the blocking list).
MATCH (o:Object)
WHERE o.snapshot_id = $snapshot_id
UNWIND range(1, size($idx)) AS i
WITH o, i WHERE o.id = CAST($object_id AS STRING[])[i]
CREATE (o)-[:REJECTED]->
       (x:RejectedCandidate {uid: CAST($uid AS STRING[])[i],
                             snapshot_id: $snapshot_id, idx: CAST($idx AS INT64[])[i], object_id: CAST($object_id AS STRING[])[i],
                             grasp_type: CAST($grasp_type AS STRING[])[i], reason: CAST($reason AS STRING[])[i],
                             blocking: CAST($blocking AS STRING[][])[i],
                             constraint_id: CAST($constraint_id AS STRING[])[i], detail: CAST($detail AS STRING[])[i]})
WITH x, i
UNWIND CAST($blockers AS INT64[][])[i] AS j
MATCH (t:Object)
WHERE t.snapshot_id = $snapshot_id AND t.id = CAST($b_dst AS STRING[])[j]
CREATE (x)-[:BLOCKED_BY {idx: CAST($b_idx AS INT64[])[j]}]->(t)

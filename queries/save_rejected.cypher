// Rejected candidates, tied to their object, and the objects that block them.
// Columns: $uid, $snapshot_id, $idx, $object_id, $object_uid, $grasp_type, $reason,
// $blocking (ids, in order), $constraint_id, $detail, $blockers (1-based positions in the
// blocker columns); blocker columns: $b_dst_uid (objects), $b_idx (position in the
// blocking list); $snapshot_ids: the snapshots of the batch.
MATCH (o:Object)
WHERE list_position(CAST($snapshot_ids AS STRING[]), o.snapshot_id) > 0
UNWIND range(1, size(CAST($uid AS STRING[]))) AS i
WITH o, i WHERE o.uid = CAST($object_uid AS STRING[])[i]
CREATE (o)-[:REJECTED]->
       (x:RejectedCandidate {uid: CAST($uid AS STRING[])[i], snapshot_id: CAST($snapshot_id AS STRING[])[i],
                             idx: CAST($idx AS INT64[])[i], object_id: CAST($object_id AS STRING[])[i],
                             grasp_type: CAST($grasp_type AS STRING[])[i], reason: CAST($reason AS STRING[])[i],
                             blocking: CAST($blocking AS STRING[][])[i],
                             constraint_id: CAST($constraint_id AS STRING[])[i], detail: CAST($detail AS STRING[])[i]})
WITH x, i
UNWIND CAST($blockers AS INT64[][])[i] AS j
MATCH (t:Object)
WHERE list_position(CAST($snapshot_ids AS STRING[]), t.snapshot_id) > 0 AND t.uid = CAST($b_dst_uid AS STRING[])[j]
CREATE (x)-[:BLOCKED_BY {idx: CAST($b_idx AS INT64[])[j]}]->(t)

// Pre-grasp actions of the snapshots of a batch, each with the object it moves and the
// grasp it enables. Columns: $uid, $id, $snapshot_id, $kind, $object_id, $object_uid,
// $target_id, $direction_x, $direction_y, $distance, $reason, $enables (a grasp id of the
// snapshot), $enables_uid; $snapshot_ids: the snapshots of the batch.
UNWIND range(1, size(CAST($uid AS STRING[]))) AS i
MATCH (o:Object), (g:Grasp)
WHERE list_position(CAST($snapshot_ids AS STRING[]), o.snapshot_id) > 0 AND o.uid = CAST($object_uid AS STRING[])[i]
  AND list_position(CAST($snapshot_ids AS STRING[]), g.snapshot_id) > 0 AND g.uid = CAST($enables_uid AS STRING[])[i]
CREATE (a:PreGraspAction {uid: CAST($uid AS STRING[])[i], id: CAST($id AS STRING[])[i],
                          snapshot_id: CAST($snapshot_id AS STRING[])[i], kind: CAST($kind AS STRING[])[i],
                          object_id: CAST($object_id AS STRING[])[i], target_id: CAST($target_id AS STRING[])[i],
                          direction_x: CAST($direction_x AS DOUBLE[])[i], direction_y: CAST($direction_y AS DOUBLE[])[i],
                          distance: CAST($distance AS DOUBLE[])[i], reason: CAST($reason AS STRING[])[i],
                          enables: CAST($enables AS STRING[])[i]}),
       (a)-[:MOVES]->(o), (a)-[:ENABLES]->(g)

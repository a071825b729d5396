// Constraints and obstacles of the snapshots of a batch, with the neighbour relations
// that point to them from objects (the objects are stored first).
// Columns: $uid, $id, $snapshot_id, $kind, $side, $table_id, $usable, $neighbours (1-based
// positions in the neighbour columns); neighbour columns: $n_src_uid (objects), $n_kind,
// $n_mpv_x, $n_mpv_y, $n_magnitude, $n_grasp_id; $snapshot_ids: the snapshots of the batch.
MATCH (s:Snapshot)
WHERE list_position(CAST($snapshot_ids AS STRING[]), s.id) > 0
UNWIND range(1, size(CAST($uid AS STRING[]))) AS i
WITH s, i WHERE s.id = CAST($snapshot_id AS STRING[])[i]
CREATE (s)-[:SNAPSHOT_HAS_CONSTRAINT]->
       (c:Constraint {uid: CAST($uid AS STRING[])[i], id: CAST($id AS STRING[])[i],
                      snapshot_id: CAST($snapshot_id AS STRING[])[i], kind: CAST($kind AS STRING[])[i],
                      side: CAST($side AS STRING[])[i], table_id: CAST($table_id AS STRING[])[i],
                      usable: CAST($usable AS BOOLEAN[])[i]})
WITH c, i
UNWIND CAST($neighbours AS INT64[][])[i] AS j
MATCH (a:Object)
WHERE list_position(CAST($snapshot_ids AS STRING[]), a.snapshot_id) > 0 AND a.uid = CAST($n_src_uid AS STRING[])[j]
CREATE (a)-[:NEIGHBOUR {kind: CAST($n_kind AS STRING[])[j], mpv_x: CAST($n_mpv_x AS DOUBLE[])[j],
                        mpv_y: CAST($n_mpv_y AS DOUBLE[])[j], magnitude: CAST($n_magnitude AS DOUBLE[])[j],
                        grasp_id: CAST($n_grasp_id AS STRING[])[j]}]->(c)

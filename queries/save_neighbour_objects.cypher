// Neighbour relations between objects. Columns: $src_uid, $dst_uid (objects), $kind,
// $mpv_x, $mpv_y, $magnitude, $grasp_id; $snapshot_ids: the snapshots of the batch.
MATCH (a:Object)
WHERE list_position(CAST($snapshot_ids AS STRING[]), a.snapshot_id) > 0
UNWIND range(1, size(CAST($src_uid AS STRING[]))) AS i
WITH a, i WHERE a.uid = CAST($src_uid AS STRING[])[i]
MATCH (b:Object)
WHERE list_position(CAST($snapshot_ids AS STRING[]), b.snapshot_id) > 0 AND b.uid = CAST($dst_uid AS STRING[])[i]
CREATE (a)-[:NEIGHBOUR {kind: CAST($kind AS STRING[])[i], mpv_x: CAST($mpv_x AS DOUBLE[])[i], mpv_y: CAST($mpv_y AS DOUBLE[])[i],
                        magnitude: CAST($magnitude AS DOUBLE[])[i], grasp_id: CAST($grasp_id AS STRING[])[i]}]->(b)

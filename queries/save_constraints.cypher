// Constraints and obstacles of a snapshot, with the neighbour relations that point to
// them from objects (the objects are stored first).
// Columns: $uid, $id, $kind, $side, $table_id, $usable, $neighbours (1-based positions in
// the neighbour columns); neighbour columns: $n_src (object ids), $n_kind, $n_mpv_x,
// $n_mpv_y, $n_magnitude, $n_grasp_id.
MATCH (s:Snapshot {id: $snapshot_id})
UNWIND range(1, size($id)) AS i
CREATE (s)-[:SNAPSHOT_HAS_CONSTRAINT]->
       (c:Constraint {uid: CAST($uid AS STRING[])[i], id: CAST($id AS STRING[])[i],
                      snapshot_id: $snapshot_id, kind: CAST($kind AS STRING[])[i],
                      side: CAST($side AS STRING[])[i], table_id: CAST($table_id AS STRING[])[i],
                      usable: CAST($usable AS BOOLEAN[])[i]})
WITH c, i
UNWIND CAST($neighbours AS INT64[][])[i] AS j
MATCH (a:Object)
WHERE a.snapshot_id = $snapshot_id AND a.id = CAST($n_src AS STRING[])[j]
CREATE (a)-[:NEIGHBOUR {kind: CAST($n_kind AS STRING[])[j], mpv_x: CAST($n_mpv_x AS DOUBLE[])[j],
                        mpv_y: CAST($n_mpv_y AS DOUBLE[])[j], magnitude: CAST($n_magnitude AS DOUBLE[])[j],
                        grasp_id: CAST($n_grasp_id AS STRING[])[j]}]->(c)

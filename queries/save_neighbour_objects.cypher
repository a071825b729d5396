// Neighbour relations between objects. Columns: $src, $dst (object ids), $kind, $mpv_x,
// $mpv_y, $magnitude, $grasp_id.
MATCH (a:Object)
WHERE a.snapshot_id = $snapshot_id
UNWIND range(1, size($src)) AS i
WITH a, i WHERE a.id = CAST($src AS STRING[])[i]
MATCH (b:Object)
WHERE b.snapshot_id = $snapshot_id AND b.id = CAST($dst AS STRING[])[i]
CREATE (a)-[:NEIGHBOUR {kind: CAST($kind AS STRING[])[i], mpv_x: CAST($mpv_x AS DOUBLE[])[i], mpv_y: CAST($mpv_y AS DOUBLE[])[i],
                        magnitude: CAST($magnitude AS DOUBLE[])[i], grasp_id: CAST($grasp_id AS STRING[])[i]}]->(b)

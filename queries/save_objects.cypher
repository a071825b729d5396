// Objects seen by the robot root, with their pose in the robot frame (rx ... ryaw), and
// the catalog entry each is an instance of. Columns: $uid, $id, $type, $shape, $x, $y, $z,
// $yaw, $fragility, $vision_score, $support, $ordered, $rx, $ry, $rz, $rroll, $rpitch, $ryaw.
MATCH (rb:Robot {uid: $robot_uid})
UNWIND range(1, size($id)) AS i
CREATE (rb)-[:ROBOT_SEES {x: CAST($rx AS DOUBLE[])[i], y: CAST($ry AS DOUBLE[])[i], z: CAST($rz AS DOUBLE[])[i], roll: CAST($rroll AS DOUBLE[])[i], pitch: CAST($rpitch AS DOUBLE[])[i], yaw: CAST($ryaw AS DOUBLE[])[i]}]->
       (o:Object {uid: CAST($uid AS STRING[])[i], id: CAST($id AS STRING[])[i], snapshot_id: $snapshot_id,
                  type: CAST($type AS STRING[])[i], shape: CAST($shape AS STRING[])[i], x: CAST($x AS DOUBLE[])[i], y: CAST($y AS DOUBLE[])[i], z: CAST($z AS DOUBLE[])[i], yaw: CAST($yaw AS DOUBLE[])[i],
                  fragility: CAST($fragility AS DOUBLE[])[i], vision_score: CAST($vision_score AS DOUBLE[])[i], support: CAST($support AS STRING[])[i],
                  ordered: CAST($ordered AS BOOLEAN[])[i], modelled: true})
WITH o
MATCH (c:CatalogEntry {type: o.type})
CREATE (o)-[:INSTANCE_OF]->(c)

// The snapshots of a batch, each with its robot root and the objects it sees: their
// pose in the robot frame (rx ... ryaw) and the catalog entry each is an instance of.
// First the objects outside the world models that relations refer to (modelled =
// false; stub columns: $st_uid, $st_id, $st_snapshot_id); the count that follows them
// leaves one row, with or without stubs.
// Snapshot columns: $id, $seq, $created_at, $scene_name, $ordered_types, $hir_length,
// $extras, $n_objects, $n_grasps, $n_rejected, $robot_uid, $robot_name, $capability_map,
// $T_robot_bin, $objects (1-based positions of the snapshot's objects in the object
// columns); object columns: $o_uid, $o_id, $o_snapshot_id, $o_type, $o_shape, $o_x, $o_y,
// $o_z, $o_yaw, $o_fragility, $o_vision_score, $o_support, $o_ordered, $o_rx, $o_ry, $o_rz,
// $o_rroll, $o_rpitch, $o_ryaw.
UNWIND range(1, size(CAST($st_uid AS STRING[]))) AS i
CREATE (:Object {uid: CAST($st_uid AS STRING[])[i], id: CAST($st_id AS STRING[])[i],
                 snapshot_id: CAST($st_snapshot_id AS STRING[])[i], modelled: false})
WITH count(*) AS stubs
UNWIND range(1, size(CAST($id AS STRING[]))) AS k
CREATE (s:Snapshot {id: CAST($id AS STRING[])[k], snapshot_id: CAST($id AS STRING[])[k], seq: CAST($seq AS INT64[])[k],
                    created_at: CAST($created_at AS DOUBLE[])[k], scene_name: CAST($scene_name AS STRING[])[k],
                    ordered_types: CAST($ordered_types AS STRING[][])[k], hir_length: CAST($hir_length AS DOUBLE[])[k],
                    extras: CAST($extras AS STRING[])[k], n_objects: CAST($n_objects AS INT64[])[k],
                    n_grasps: CAST($n_grasps AS INT64[])[k], n_rejected: CAST($n_rejected AS INT64[])[k]})
       -[:SNAPSHOT_HAS_ROBOT]->
       (rb:Robot {uid: CAST($robot_uid AS STRING[])[k], snapshot_id: CAST($id AS STRING[])[k],
                  name: CAST($robot_name AS STRING[])[k], capability_map: CAST($capability_map AS STRING[])[k],
                  T_robot_bin: CAST($T_robot_bin AS DOUBLE[][])[k]})
WITH rb, k
UNWIND CAST($objects AS INT64[][])[k] AS i
CREATE (rb)-[:ROBOT_SEES {x: CAST($o_rx AS DOUBLE[])[i], y: CAST($o_ry AS DOUBLE[])[i], z: CAST($o_rz AS DOUBLE[])[i],
                          roll: CAST($o_rroll AS DOUBLE[])[i], pitch: CAST($o_rpitch AS DOUBLE[])[i],
                          yaw: CAST($o_ryaw AS DOUBLE[])[i]}]->
       (o:Object {uid: CAST($o_uid AS STRING[])[i], id: CAST($o_id AS STRING[])[i],
                  snapshot_id: CAST($o_snapshot_id AS STRING[])[i], type: CAST($o_type AS STRING[])[i],
                  shape: CAST($o_shape AS STRING[])[i], x: CAST($o_x AS DOUBLE[])[i], y: CAST($o_y AS DOUBLE[])[i],
                  z: CAST($o_z AS DOUBLE[])[i], yaw: CAST($o_yaw AS DOUBLE[])[i],
                  fragility: CAST($o_fragility AS DOUBLE[])[i], vision_score: CAST($o_vision_score AS DOUBLE[])[i],
                  support: CAST($o_support AS STRING[])[i], ordered: CAST($o_ordered AS BOOLEAN[])[i], modelled: true})
WITH o
MATCH (c:CatalogEntry {type: o.type})
CREATE (o)-[:INSTANCE_OF]->(c)

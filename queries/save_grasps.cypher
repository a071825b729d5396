// Grasp nodes of the snapshots of a batch, each tied to its object and reachable from
// its robot root; for wall and edge grasps the constraint they use, their intermediate
// poses (reachable too) and the first link of each path chain (object -> first pose). A
// grasp with a path always uses a constraint, so the rows left after the constraint
// match are those with paths.
// Grasp columns: $uid, $id, $snapshot_id, $robot_uid, $object_id, $object_uid, $grasp_type,
// $constraint_id, $constraint_uid, $gp, $pp (the grasp and pregrasp poses, {x, y, z, roll,
// pitch, yaw}), $fragility, $vision_score, $capability_index, $mpv_magnitude,
// $neighbourhood_mpv, $clutter_mpv, $pinned, $constraint_distance, $path_length, $poses
// (1-based positions of the grasp's poses in the pose columns), and the finger-aware
// placement: $finger_yaw, $finger_rotation (rad), $finger_opening (deg), $finger_clearance,
// $finger_overlap (m), $finger_contacts, $finger_bound (ids), $finger_feasible;
// $requires_action (the pre-grasp action that enables the grasp, null when none).
// Pose columns: $p_uid, $p_id, $p_snapshot_id, $p_idx, $p_x ... $p_yaw,
// $p_reachability_index, $p_capability_index. $snapshot_ids: the snapshots of the batch.
MATCH (o:Object)
WHERE list_position(CAST($snapshot_ids AS STRING[]), o.snapshot_id) > 0
UNWIND range(1, size(CAST($uid AS STRING[]))) AS i
WITH o, i WHERE o.uid = CAST($object_uid AS STRING[])[i]
MATCH (rb:Robot)
WHERE list_position(CAST($snapshot_ids AS STRING[]), rb.snapshot_id) > 0 AND rb.uid = CAST($robot_uid AS STRING[])[i]
CREATE (o)-[:HAS_GRASP]->
       (g:Grasp {uid: CAST($uid AS STRING[])[i], id: CAST($id AS STRING[])[i],
                 snapshot_id: CAST($snapshot_id AS STRING[])[i],
                 object_id: CAST($object_id AS STRING[])[i], grasp_type: CAST($grasp_type AS STRING[])[i],
                 constraint_id: CAST($constraint_id AS STRING[])[i],
                 grasp_pose: CAST($gp AS STRUCT(x DOUBLE, y DOUBLE, z DOUBLE, roll DOUBLE, pitch DOUBLE, yaw DOUBLE)[])[i],
                 pregrasp_pose: CAST($pp AS STRUCT(x DOUBLE, y DOUBLE, z DOUBLE, roll DOUBLE, pitch DOUBLE, yaw DOUBLE)[])[i],
                 fragility: CAST($fragility AS DOUBLE[])[i], vision_score: CAST($vision_score AS DOUBLE[])[i],
                 capability_index: CAST($capability_index AS DOUBLE[])[i], mpv_magnitude: CAST($mpv_magnitude AS DOUBLE[])[i],
                 neighbourhood_mpv: CAST($neighbourhood_mpv AS DOUBLE[])[i],
                 clutter_mpv: CAST($clutter_mpv AS DOUBLE[])[i], pinned: CAST($pinned AS INT64[])[i],
                 constraint_distance: CAST($constraint_distance AS DOUBLE[])[i],
                 path_length: CAST($path_length AS INT64[])[i],
                 finger_yaw: CAST($finger_yaw AS DOUBLE[])[i], finger_rotation: CAST($finger_rotation AS DOUBLE[])[i],
                 finger_opening: CAST($finger_opening AS DOUBLE[])[i], finger_clearance: CAST($finger_clearance AS DOUBLE[])[i],
                 finger_overlap: CAST($finger_overlap AS DOUBLE[])[i],
                 finger_contacts: CAST($finger_contacts AS STRING[][])[i], finger_bound: CAST($finger_bound AS STRING[][])[i],
                 finger_feasible: CAST($finger_feasible AS BOOLEAN[])[i],
                 requires_action: CAST($requires_action AS STRING[])[i]}),
       (rb)-[:REACHABLE {capability_index: CAST($capability_index AS DOUBLE[])[i]}]->(g)
WITH rb, o, g, i
MATCH (c:Constraint)
WHERE list_position(CAST($snapshot_ids AS STRING[]), c.snapshot_id) > 0 AND c.uid = CAST($constraint_uid AS STRING[])[i]
CREATE (g)-[:USES {distance: CAST($constraint_distance AS DOUBLE[])[i]}]->(c)
WITH rb, o, g, i
UNWIND CAST($poses AS INT64[][])[i] AS j
CREATE (rb)-[:REACHABLE {capability_index: CAST($p_capability_index AS DOUBLE[])[j]}]->
       (p:Pose {uid: CAST($p_uid AS STRING[])[j], id: CAST($p_id AS STRING[])[j],
                snapshot_id: CAST($p_snapshot_id AS STRING[])[j], grasp_id: CAST($id AS STRING[])[i],
                idx: CAST($p_idx AS INT64[])[j], x: CAST($p_x AS DOUBLE[])[j], y: CAST($p_y AS DOUBLE[])[j],
                z: CAST($p_z AS DOUBLE[])[j], roll: CAST($p_roll AS DOUBLE[])[j], pitch: CAST($p_pitch AS DOUBLE[])[j],
                yaw: CAST($p_yaw AS DOUBLE[])[j], reachability_index: CAST($p_reachability_index AS DOUBLE[])[j],
                capability_index: CAST($p_capability_index AS DOUBLE[])[j]})
WITH o, p, j
WHERE CAST($p_idx AS INT64[])[j] = 0
CREATE (o)-[:VIA {step: 0}]->(p)

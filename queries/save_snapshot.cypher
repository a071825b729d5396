// One snapshot, its robot root, and the objects outside the world model that relations
// refer to (modelled = false). Stub columns: $stub_uid, $stub_id; they always hold one
// entry (a placeholder when there are none) and only the first $n_stubs are stored.
CREATE (s:Snapshot {id: $id, snapshot_id: $id, seq: $seq, created_at: $created_at,
                    scene_name: $scene_name, ordered_types: $ordered_types,
                    hir_length: $hir_length, extras: $extras, n_objects: $n_objects,
                    n_grasps: $n_grasps, n_rejected: $n_rejected})
       -[:SNAPSHOT_HAS_ROBOT]->
       (:Robot {uid: $robot_uid, snapshot_id: $id, name: $robot_name,
                capability_map: $capability_map, T_robot_bin: $T_robot_bin})
WITH s
UNWIND range(1, $n_stubs) AS i
CREATE (:Object {uid: CAST($stub_uid AS STRING[])[i], id: CAST($stub_id AS STRING[])[i],
                 snapshot_id: $id, modelled: false})

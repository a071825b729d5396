// One snapshot's own properties.
MATCH (s:Snapshot {id: $snapshot_id})
RETURN s.id, s.created_at, s.scene_name, s.ordered_types, s.hir_length, s.extras,
       s.n_objects, s.n_grasps, s.n_rejected, s.seq

// Snapshots, newest first.
MATCH (s:Snapshot)
RETURN s.id, s.created_at, s.scene_name, s.ordered_types, s.n_objects, s.n_grasps, s.n_rejected, s.seq
ORDER BY s.seq DESC
LIMIT $limit

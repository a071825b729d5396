// Grasp nodes of a snapshot: the input of Algorithm 1 (step 1). Their intermediate
// poses come from grasp_path_poses.
MATCH (g:Grasp)
WHERE g.snapshot_id = $snapshot_id
RETURN g.id, g.object_id, g.grasp_type, g.constraint_id, g.capability_index,
       g.mpv_magnitude, g.neighbourhood_mpv, g.clutter_mpv, g.pinned, g.constraint_distance, g.vision_score,
       g.fragility, g.grasp_pose, g.pregrasp_pose
ORDER BY g.id

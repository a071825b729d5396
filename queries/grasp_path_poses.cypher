// Intermediate poses of the grasps of a snapshot, by grasp and position on the path.
MATCH (p:Pose)
WHERE p.snapshot_id = $snapshot_id
RETURN p.grasp_id, p.idx, p.x, p.y, p.z, p.roll, p.pitch, p.yaw

// Last links of the path chains: last pose -> grasp. Columns: $src_uid (poses), $dst_uid
// (grasps), $step; $snapshot_ids: the snapshots of the batch.
MATCH (a:Pose)
WHERE list_position(CAST($snapshot_ids AS STRING[]), a.snapshot_id) > 0
UNWIND range(1, size(CAST($src_uid AS STRING[]))) AS i
WITH a, i WHERE a.uid = CAST($src_uid AS STRING[])[i]
MATCH (b:Grasp)
WHERE list_position(CAST($snapshot_ids AS STRING[]), b.snapshot_id) > 0 AND b.uid = CAST($dst_uid AS STRING[])[i]
CREATE (a)-[:VIA {step: CAST($step AS INT64[])[i]}]->(b)

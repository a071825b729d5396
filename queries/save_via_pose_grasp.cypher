// Last links of the path chains: last pose -> grasp. Columns: $src (pose ids), $dst
// (grasp ids), $step.
MATCH (a:Pose)
WHERE a.snapshot_id = $snapshot_id
UNWIND range(1, size($src)) AS i
WITH a, i WHERE a.id = CAST($src AS STRING[])[i]
MATCH (b:Grasp)
WHERE b.snapshot_id = $snapshot_id AND b.id = CAST($dst AS STRING[])[i]
CREATE (a)-[:VIA {step: CAST($step AS INT64[])[i]}]->(b)

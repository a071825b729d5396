// Tie an attempt to the grasp node it executed, when that grasp is stored.
MATCH (a:Attempt {id: $id}), (g:Grasp {uid: $grasp_uid})
CREATE (a)-[:ATTEMPT_USES_GRASP]->(g)

// Remove an attempt's links to snapshot, grasp and object (before they are set again).
MATCH (a:Attempt {id: $id})-[r:ATTEMPT_ON_SNAPSHOT|ATTEMPT_USES_GRASP|ATTEMPT_TARGETS]->()
DELETE r

// Tie an attempt to the object node it targeted, when that object is stored.
MATCH (a:Attempt {id: $id}), (o:Object {uid: $object_uid})
CREATE (a)-[:ATTEMPT_TARGETS]->(o)

// Neighbours of one object (objects, walls, tables), largest push first.
MATCH (o:Object {uid: $object_uid})-[n:NEIGHBOUR]->(b)
RETURN b.id, label(b), n.kind, n.mpv_x, n.mpv_y, n.magnitude, n.grasp_id
ORDER BY n.magnitude DESC, b.id

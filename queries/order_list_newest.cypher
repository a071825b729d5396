// Orders, newest first.
MATCH (o:CustomerOrder)
RETURN o.id, o.state, o.items, o.reason, o.created_at, o.updated_at, o.data, o.last_seq
ORDER BY o.created_at DESC, o.id DESC
LIMIT $limit

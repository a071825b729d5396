// Orders, oldest first.
MATCH (o:CustomerOrder)
RETURN o.id, o.state, o.items, o.reason, o.created_at, o.updated_at, o.data, o.last_seq
ORDER BY o.created_at, o.id
LIMIT $limit

// One order.
MATCH (o:CustomerOrder {id: $id})
RETURN o.id, o.state, o.items, o.reason, o.created_at, o.updated_at, o.data, o.last_seq

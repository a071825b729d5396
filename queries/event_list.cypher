// Events of an order after a seq, in order.
MATCH (o:CustomerOrder {id: $order_id})-[:ORDER_HAS_EVENT]->(e:Event)
WHERE e.seq > $after_seq
RETURN e.seq, e.kind, e.ts, e.data
ORDER BY e.seq
LIMIT $limit

// Attempts of an order, in the order they started.
MATCH (:CustomerOrder {id: $order_id})-[:ORDER_HAS_ATTEMPT]->(a:Attempt)
RETURN a.data, a.started_at, a.id
ORDER BY a.started_at, a.id

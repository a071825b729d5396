// Insert or replace an order; its event counter starts at 0 and is kept on update.
MERGE (o:CustomerOrder {id: $id})
ON CREATE SET o.last_seq = 0, o.created_at = $created_at
SET o.state = $state, o.items = $items, o.reason = $reason,
    o.created_at = CASE WHEN $created_given THEN $created_at ELSE o.created_at END,
    o.updated_at = $updated_at, o.data = $data

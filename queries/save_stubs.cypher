// The objects outside the world models of a batch that relations refer to
// (modelled = false). Columns: $uid, $id, $snapshot_id.
UNWIND range(1, size(CAST($uid AS STRING[]))) AS i
CREATE (:Object {uid: CAST($uid AS STRING[])[i], id: CAST($id AS STRING[])[i],
                 snapshot_id: CAST($snapshot_id AS STRING[])[i], modelled: false})

// Orders, their attempts and their events (the order state machine). JSON documents
// are STRING properties; times are unix time (s).

// A customer order. items: JSON list; data: JSON object of the order document's other
// fields; last_seq: seq of its last event.
CREATE NODE TABLE IF NOT EXISTS CustomerOrder(
    id STRING,
    state STRING,
    items STRING,
    reason STRING,
    created_at DOUBLE,
    updated_at DOUBLE,
    data STRING,
    last_seq INT64,
    PRIMARY KEY (id)
);

// One grasp attempt and its outcome. data: the whole attempt as a JSON object;
// stiffness_level / stiffness_value: the hand setting used, when given.
CREATE NODE TABLE IF NOT EXISTS Attempt(
    id STRING,
    order_id STRING,
    object_id STRING,
    grasp_id STRING,
    snapshot_id STRING,
    grasp_type STRING,
    outcome STRING,
    stiffness_level STRING,
    stiffness_value DOUBLE,
    started_at DOUBLE,
    ended_at DOUBLE,
    detail STRING,
    data STRING,
    PRIMARY KEY (id)
);

// A transition, attempt or outcome of an order. uid: "<order id>#<seq>"; seq counts
// from 1 per order; data: JSON object.
CREATE NODE TABLE IF NOT EXISTS Event(
    uid STRING,
    order_id STRING,
    seq INT64,
    kind STRING,
    ts DOUBLE,
    data STRING,
    PRIMARY KEY (uid)
);

CREATE REL TABLE IF NOT EXISTS ORDER_HAS_EVENT(FROM CustomerOrder TO Event, ONE_MANY);

CREATE REL TABLE IF NOT EXISTS ORDER_HAS_ATTEMPT(FROM CustomerOrder TO Attempt, ONE_MANY);

// The grasp node an attempt executed, the snapshot it was planned in, the object it targeted.
CREATE REL TABLE IF NOT EXISTS ATTEMPT_USES_GRASP(FROM Attempt TO Grasp, MANY_ONE);

CREATE REL TABLE IF NOT EXISTS ATTEMPT_ON_SNAPSHOT(FROM Attempt TO Snapshot, MANY_ONE);

CREATE REL TABLE IF NOT EXISTS ATTEMPT_TARGETS(FROM Attempt TO Object, MANY_ONE);

"""Orders and their execution: the order state machine (paper Section III) and the
service that queues orders on the cell, persists them and reports their progress."""

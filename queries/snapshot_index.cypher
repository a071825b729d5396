// Every snapshot id with its insertion counter, oldest first (loaded at start).
MATCH (s:Snapshot)
RETURN s.id, s.seq
ORDER BY s.seq

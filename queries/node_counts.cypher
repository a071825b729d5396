// Number of nodes per table.
MATCH (n)
RETURN label(n), count(*)

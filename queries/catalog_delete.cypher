// Delete one catalog entry; objects of past snapshots keep their type property.
MATCH (c:CatalogEntry {type: $type})
DETACH DELETE c

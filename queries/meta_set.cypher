// Set one metadata value of the store.
MERGE (m:GraphMeta {key: $key})
SET m.value = $value

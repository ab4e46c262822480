/*
 * hash.h - SHA-256 of a file, for the provenance of a run (nettle).
 *
 * Reads the file sequentially in 1 MiB blocks; it does not interpret it.
 * Invariant: the digest is of the bytes on disk, whatever reads them later.
 */
#ifndef IMPACTD_HASH_H
#define IMPACTD_HASH_H

#include <stddef.h>

/*
 * Hash the file at path. hex: output [size: 65], lowercase, NUL-terminated.
 * Returns 0 or a negative errno (not logged: the caller names the file).
 */
int hash_file_sha256(const char *path, char hex[65]);

#endif

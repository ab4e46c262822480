/*
 * hash.h - SHA-256 of an open file, for the provenance of a run (nettle).
 *
 * Reads the file with pread in 1 MiB blocks, from its start, without
 * moving its offset, so it may hash the very file another reader decodes;
 * it does not interpret it. Invariant: the digest is of the bytes of that
 * open file, whatever its path names later.
 */
#ifndef IMPACTD_HASH_H
#define IMPACTD_HASH_H

#include <stddef.h>

/*
 * Hash the open file fd (borrowed). hex: output [size: 65], lowercase,
 * NUL-terminated. Returns 0 or a negative errno (not logged: the caller
 * names the file). Any thread.
 */
int hash_fd_sha256(int fd, char hex[65]);

#endif

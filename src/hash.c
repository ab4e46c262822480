/*
 * hash.c - SHA-256 of an open file (see hash.h).
 */
#include "hash.h"

#include <errno.h>
#include <fcntl.h>
#include <nettle/sha2.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

int hash_fd_sha256(int fd, char hex[65])
{
	struct sha256_ctx ctx;
	uint8_t digest[SHA256_DIGEST_SIZE];
	size_t bufsz = 1 << 20;
	off_t off = 0;
	uint8_t *buf;
	ssize_t n;
	int rc = 0;

	if ((buf = malloc(bufsz)) == NULL)
		return -ENOMEM;
	posix_fadvise(fd, 0, 0, POSIX_FADV_SEQUENTIAL);
	sha256_init(&ctx);
	while ((n = pread(fd, buf, bufsz, off)) != 0) {	/* the file's offset is the decoder's */
		if (n < 0) {
			if (errno == EINTR)
				continue;
			rc = -errno;
			break;
		}
		sha256_update(&ctx, (size_t)n, buf);
		off += n;
	}
	free(buf);
	if (rc < 0)
		return rc;
	sha256_digest(&ctx, sizeof(digest), digest);
	for (size_t i = 0; i < sizeof(digest); i++)
		snprintf(hex + 2 * i, 3, "%02x", digest[i]);
	return 0;
}

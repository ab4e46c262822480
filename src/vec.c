/*
 * vec.c - growing an array by doubling (see vec.h).
 */
#include "vec.h"

#include <errno.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

int vec_grow(void *items, size_t *cap, size_t n, size_t size, size_t first)
{
	size_t want = *cap ? 2 * *cap : first;
	void *p, *q;

	if (n < *cap)
		return 0;
	if (want == 0 || want > SIZE_MAX / 2 / size)
		return -ENOMEM;
	memcpy(&p, items, sizeof(p));	/* the caller's T *, whatever T */
	if ((q = realloc(p, want * size)) == NULL)
		return -ENOMEM;
	memcpy(items, &q, sizeof(q));
	*cap = want;
	return 0;
}

int vec_grow_columns(double **const cols[], size_t ncols, size_t *cap, size_t n, size_t first)
{
	size_t grown = *cap;

	for (size_t i = 0; i < ncols; i++) {
		grown = *cap;
		if (vec_grow(cols[i], &grown, n, sizeof(double), first) < 0)
			return -ENOMEM;
	}
	*cap = grown;
	return 0;
}

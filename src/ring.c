/*
 * ring.c - single-producer single-consumer ring of frames (see ring.h).
 */
#include "ring.h"

#include <errno.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>

struct ring {
	size_t nch;		/* floats per frame */
	size_t cap;		/* frames, power of two */
	float *data;		/* [cap * nch] */
	_Alignas(64) atomic_size_t head;	/* frames written (producer) */
	_Alignas(64) atomic_size_t tail;	/* frames read (consumer) */
};

int ring_create(struct ring **out, size_t nch, size_t capacity)
{
	struct ring *r;
	size_t cap = 1;

	if (nch == 0 || capacity == 0 || capacity > ((size_t)1 << 30))
		return -EINVAL;
	while (cap < capacity)
		cap <<= 1;
	r = aligned_alloc(64, sizeof(*r));
	if (r == NULL)
		return -ENOMEM;
	memset(r, 0, sizeof(*r));
	r->nch = nch;
	r->cap = cap;
	r->data = malloc(sizeof(float) * cap * nch);
	if (r->data == NULL) {
		free(r);
		return -ENOMEM;
	}
	atomic_init(&r->head, 0);
	atomic_init(&r->tail, 0);
	*out = r;
	return 0;
}

void ring_destroy(struct ring *r)
{
	if (r == NULL)
		return;
	free(r->data);
	free(r);
}

/* Copy n frames between the ring at frame position pos and a linear buffer. */
static void ring_copy(const struct ring *r, size_t pos, float *lin, size_t n, int to_ring)
{
	size_t i = pos & (r->cap - 1);
	size_t first = n < r->cap - i ? n : r->cap - i;

	if (to_ring) {
		memcpy(r->data + i * r->nch, lin, first * r->nch * sizeof(float));
		memcpy(r->data, lin + first * r->nch, (n - first) * r->nch * sizeof(float));
	} else {
		memcpy(lin, r->data + i * r->nch, first * r->nch * sizeof(float));
		memcpy(lin + first * r->nch, r->data, (n - first) * r->nch * sizeof(float));
	}
}

size_t ring_write(struct ring *r, const float *frames, size_t n)
{
	size_t head = atomic_load_explicit(&r->head, memory_order_relaxed);
	size_t tail = atomic_load_explicit(&r->tail, memory_order_acquire);
	size_t space = r->cap - (head - tail);

	if (n > space)
		n = space;
	if (n == 0)
		return 0;
	ring_copy(r, head, (float *)frames, n, 1);
	atomic_store_explicit(&r->head, head + n, memory_order_release);
	return n;
}

size_t ring_read(struct ring *r, float *frames, size_t max)
{
	size_t tail = atomic_load_explicit(&r->tail, memory_order_relaxed);
	size_t head = atomic_load_explicit(&r->head, memory_order_acquire);
	size_t n = head - tail;

	if (n > max)
		n = max;
	if (n == 0)
		return 0;
	ring_copy(r, tail, frames, n, 0);
	atomic_store_explicit(&r->tail, tail + n, memory_order_release);
	return n;
}

size_t ring_reserve(struct ring *r, float **frames, size_t max)
{
	size_t head = atomic_load_explicit(&r->head, memory_order_relaxed);
	size_t tail = atomic_load_explicit(&r->tail, memory_order_acquire);
	size_t i = head & (r->cap - 1), n = r->cap - (head - tail);

	if (n > r->cap - i)
		n = r->cap - i;
	if (n > max)
		n = max;
	*frames = r->data + i * r->nch;
	return n;
}

void ring_commit(struct ring *r, size_t n)
{
	size_t head = atomic_load_explicit(&r->head, memory_order_relaxed);

	atomic_store_explicit(&r->head, head + n, memory_order_release);
}

size_t ring_peek(struct ring *r, const float **frames, size_t max)
{
	size_t tail = atomic_load_explicit(&r->tail, memory_order_relaxed);
	size_t head = atomic_load_explicit(&r->head, memory_order_acquire);
	size_t i = tail & (r->cap - 1), n = head - tail;

	if (n > r->cap - i)
		n = r->cap - i;
	if (n > max)
		n = max;
	*frames = r->data + i * r->nch;
	return n;
}

void ring_consume(struct ring *r, size_t n)
{
	size_t tail = atomic_load_explicit(&r->tail, memory_order_relaxed);

	atomic_store_explicit(&r->tail, tail + n, memory_order_release);
}

size_t ring_get_fill(const struct ring *r)
{
	return atomic_load_explicit(&((struct ring *)r)->head, memory_order_acquire) -
	       atomic_load_explicit(&((struct ring *)r)->tail, memory_order_acquire);
}

size_t ring_get_capacity(const struct ring *r)
{
	return r->cap;
}

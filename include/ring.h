/*
 * ring.h - single-producer single-consumer ring of interleaved frames.
 *
 * The acquisition thread writes frames, the processing thread reads them.
 * Indices are C11 atomics with release/acquire ordering, so no lock is taken
 * on either side; the ring never blocks or sleeps (callers decide how to
 * wait). It does not interpret the samples.
 *
 * Invariant: 0 <= written - read <= capacity; a frame is read exactly once,
 * in the order written. Memory is allocated only by ring_create.
 */
#ifndef IMPACTD_RING_H
#define IMPACTD_RING_H

#include <stddef.h>

struct ring;

/*
 * Create a ring of `capacity` frames of `nch` floats (capacity is rounded up
 * to a power of two). Returns 0 or -EINVAL / -ENOMEM; *out untouched on error.
 */
int ring_create(struct ring **out, size_t nch, size_t capacity);
/* NULL is a no-op. */
void ring_destroy(struct ring *r);

/*
 * Producer: copy up to n frames from frames [size: n * nch]. Returns the
 * number of frames copied (0 when full).
 */
size_t ring_write(struct ring *r, const float *frames, size_t n);
/*
 * Consumer: copy up to max frames into frames [size: max * nch]. Returns the
 * number of frames copied (0 when empty).
 */
size_t ring_read(struct ring *r, float *frames, size_t max);

/*
 * Producer, without copying: *frames points at up to max free frames that
 * are contiguous in memory. Returns their count (0 when full). Fill them,
 * then publish them with ring_commit.
 */
size_t ring_reserve(struct ring *r, float **frames, size_t max);
/* Producer: publish n frames filled after ring_reserve (n <= that count). */
void ring_commit(struct ring *r, size_t n);

/*
 * Consumer, without copying: *frames points at up to max stored frames that
 * are contiguous in memory (a wrap shortens the run). Returns their count
 * (0 when empty). They stay valid until ring_consume.
 */
size_t ring_peek(struct ring *r, const float **frames, size_t max);
/* Consumer: release n frames returned by ring_peek (n <= that count). */
void ring_consume(struct ring *r, size_t n);

/* Frames currently stored (a snapshot; exact from either single side). */
size_t ring_get_fill(const struct ring *r);
/* Capacity in frames. */
size_t ring_get_capacity(const struct ring *r);

#endif

/*
 * level.h - every channel's live level: the last second as a scope and its
 * peak, for the technician who sets the trigger against it.
 *
 * The frames pass through level_push in stream order; each LEVEL_POINTS-th
 * of a second becomes one bucket per channel, its minimum and maximum, in
 * a ring of the last second. level_get copies the ring out, oldest bucket
 * first, with each channel's peak |x| over it. It judges nothing.
 *
 * Invariant: a snapshot holds whole buckets only, all from one moment.
 * Threads: level_push from one thread (the run's processing thread),
 * level_get from any other at the same time (a mutex guards the ring, taken
 * once per bucket by the writer); nothing is allocated after
 * level_create.
 */
#ifndef IMPACTD_LEVEL_H
#define IMPACTD_LEVEL_H

#include <stddef.h>

#define LEVEL_POINTS 100		/* buckets in the second shown */
#define LEVEL_MAX_CHANNELS 16		/* = CFG_MAX_CHANNELS */

struct level;

/* What a screen shows. */
struct level_snapshot {
	size_t nch, n;			/* channels; buckets filled so far (<= LEVEL_POINTS) */
	double seconds;			/* the span of the n buckets [s] */
	float lo[LEVEL_MAX_CHANNELS][LEVEL_POINTS], hi[LEVEL_MAX_CHANNELS][LEVEL_POINTS];
	float peak[LEVEL_MAX_CHANNELS];	/* max |x| over the buckets */
};

/* For frames of nch (1..16) channels at rate [Hz]. 0, -EINVAL or -ENOMEM. */
int level_create(struct level **out, size_t nch, double rate);
/* NULL is a no-op. */
void level_destroy(struct level *l);
/* n interleaved frames [n * nch] (borrowed), after those pushed before. */
void level_push(struct level *l, const float *frames, size_t n);
/* The last second, oldest bucket first. out: output. */
void level_get(struct level *l, struct level_snapshot *out);

#endif

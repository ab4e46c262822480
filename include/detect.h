/*
 * detect.h - impact detector: finds every hit in a continuous stream.
 *
 * A level trigger watches |x| of one channel. On a crossing it captures a
 * record of `block` frames of every channel, starting `pre` frames before
 * the crossing. After a capture it re-arms only when `holdoff` frames have
 * passed since the crossing and the trigger channel has been below half the
 * level for 1 ms, so the ringing of one hit never fires a second trigger.
 * It does not judge records (qc.c) or transform them (spec.c).
 *
 * Invariant: at most one capture is in flight. A crossing so early that the
 * pretrigger would start before the first frame, or a capture cut short by
 * the end of the stream, is reported with `truncated` set, never shifted.
 */
#ifndef IMPACTD_DETECT_H
#define IMPACTD_DETECT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

struct detect;

struct detect_params {
	size_t nch;		/* channels per frame */
	size_t trig_ch;		/* channel watched, < nch */
	double level;		/* trigger level on |x|, physical units, > 0 */
	size_t block;		/* record length [frames] */
	size_t pre;		/* frames kept before the crossing, < block */
	size_t holdoff;		/* minimum frames between two crossings */
	double rate;		/* sample rate [Hz] */
};

struct detect_hit {
	uint64_t trigger_frame;	/* frame of the crossing, from the stream's first frame */
	double time_s;		/* trigger_frame / rate [s] */
	int64_t start_frame;	/* first frame of the record (may be < 0 if truncated) */
	bool truncated;		/* record incomplete: data is not valid */
	const float *data;	/* deinterleaved [nch][block]; owned by the detector,
				   valid until the next detect_push/detect_finish */
};

/* Returns 0 or -EINVAL / -ENOMEM. */
int detect_create(struct detect **out, const struct detect_params *p);
/* NULL is a no-op. */
void detect_destroy(struct detect *d);

/*
 * Feed n frames [size: n * nch], interleaved. Stops early when a hit is
 * complete: *used tells how many frames were consumed, and the return is 1
 * (call detect_get_hit, then push the rest) or 0 (all consumed, no hit).
 */
int detect_push(struct detect *d, const float *frames, size_t n, size_t *used);
/*
 * End of stream: returns 1 and a truncated hit when a capture was in
 * flight, else 0.
 */
int detect_finish(struct detect *d);
/* The hit announced by the last 1 returned. hit: output. */
void detect_get_hit(const struct detect *d, struct detect_hit *hit);
/* Frames consumed so far. */
uint64_t detect_get_position(const struct detect *d);

#endif

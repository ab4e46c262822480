/*
 * detect.c - impact detector (see detect.h).
 *
 * History is a circular buffer of the last `cap` interleaved frames; a
 * record is copied out (deinterleaved) when its last frame arrives.
 */
#include "detect.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

enum det_state { DET_ARMED, DET_CAPTURE, DET_HOLDOFF };

struct detect {
	struct detect_params p;
	size_t cap;		/* history frames, power of two >= block */
	float *hist;		/* [cap * nch] */
	float *rec;		/* [nch * block] */
	uint64_t pos;		/* frames consumed */
	enum det_state state;
	uint64_t trig;		/* frame of the current crossing */
	int64_t start;		/* first frame of the current record */
	size_t quiet;		/* consecutive frames below level/2 */
	size_t quiet_need;	/* frames of quiet needed to re-arm */
	struct detect_hit hit;	/* last completed hit */
};

int detect_create(struct detect **out, const struct detect_params *p)
{
	struct detect *d;

	if (p->nch == 0 || p->trig_ch >= p->nch || !(p->level > 0) || p->block < 2 ||
	    p->pre >= p->block || !(p->rate > 0))
		return -EINVAL;
	d = calloc(1, sizeof(*d));
	if (d == NULL)
		return -ENOMEM;
	d->p = *p;
	d->cap = 1;
	while (d->cap < p->block)
		d->cap <<= 1;
	d->hist = malloc(sizeof(float) * d->cap * p->nch);
	d->rec = malloc(sizeof(float) * p->block * p->nch);
	if (d->hist == NULL || d->rec == NULL) {
		detect_destroy(d);
		return -ENOMEM;
	}
	d->quiet_need = (size_t)(0.001 * p->rate) + 1;
	*out = d;
	return 0;
}

void detect_destroy(struct detect *d)
{
	if (d == NULL)
		return;
	free(d->hist);
	free(d->rec);
	free(d);
}

/* Copy frames [start, start + block) out of history, deinterleaved. */
static void detect_copy_record(struct detect *d)
{
	size_t nch = d->p.nch, block = d->p.block;

	for (size_t k = 0; k < block; k++) {
		const float *f = d->hist + (((uint64_t)d->start + k) & (d->cap - 1)) * nch;

		for (size_t c = 0; c < nch; c++)
			d->rec[c * block + k] = f[c];
	}
}

static void detect_emit(struct detect *d, bool truncated)
{
	d->hit.trigger_frame = d->trig;
	d->hit.time_s = (double)d->trig / d->p.rate;
	d->hit.start_frame = d->start;
	d->hit.truncated = truncated;
	d->hit.data = truncated ? NULL : d->rec;
}

/* Append frames [size: n * nch] to the history ring in bulk. */
static void detect_remember(struct detect *d, const float *frames, size_t n)
{
	size_t nch = d->p.nch, i = d->pos & (d->cap - 1), first = n < d->cap - i ? n : d->cap - i;

	memcpy(d->hist + i * nch, frames, sizeof(float) * first * nch);
	memcpy(d->hist, frames + first * nch, sizeof(float) * (n - first) * nch);
	d->pos += n;
}

/*
 * First k in [i, n) with |x[k * stride]| >= level, or n. Blocks of 64 are
 * skipped on the largest |x| of the block, compared as integers: for
 * non-negative floats the bit patterns order like the values, and integer
 * maxima vectorise. NaN never reaches here (the driver refuses it).
 */
static size_t detect_scan(const float *x, size_t i, size_t n, size_t stride, float level)
{
	uint32_t lv;

	memcpy(&lv, &level, sizeof(lv));
	while (i + 64 <= n) {
		uint32_t top = 0;

		for (size_t k = i; k < i + 64; k++) {
			uint32_t b;

			memcpy(&b, &x[k * stride], sizeof(b));
			b &= 0x7fffffffu;		/* |x| */
			top = b > top ? b : top;
		}
		if (top >= lv)
			break;
		i += 64;
	}
	for (; i < n; i++)
		if (fabsf(x[i * stride]) >= level)
			return i;
	return n;
}

int detect_push(struct detect *d, const float *frames, size_t n, size_t *used)
{
	const size_t nch = d->p.nch, tc = d->p.trig_ch;
	const float level = (float)d->p.level, half = (float)(0.5 * d->p.level);
	size_t i = 0;

	if (n > d->cap)		/* the history must hold a whole record's worth per call */
		n = d->cap;
	while (i < n) {
		uint64_t now = d->pos + i;

		switch (d->state) {
		case DET_HOLDOFF:
			for (; i < n; i++) {
				now = d->pos + i;
				d->quiet = fabsf(frames[i * nch + tc]) < half ? d->quiet + 1 : 0;
				if (now - d->trig >= d->p.holdoff && d->quiet >= d->quiet_need)
					break;
			}
			if (i == n)
				break;
			d->state = DET_ARMED;
			/* this frame may already be the next crossing */
			__attribute__((fallthrough));
		case DET_ARMED:
			i = detect_scan(frames + tc, i, n, nch, level);
			if (i == n)
				break;
			now = d->pos + i;
			d->trig = now;
			d->start = (int64_t)now - (int64_t)d->p.pre;
			d->state = DET_CAPTURE;
			__attribute__((fallthrough));
		case DET_CAPTURE: {
			int64_t last = d->start + (int64_t)d->p.block - 1;	/* the record's last frame */
			size_t need = (size_t)(last - (int64_t)d->pos);

			if (need >= n) {
				i = n;
				break;
			}
			/* the record completes at frame index `need` of this call */
			detect_remember(d, frames, need + 1);
			if (d->start >= 0)
				detect_copy_record(d);
			detect_emit(d, d->start < 0);
			d->state = DET_HOLDOFF;
			d->quiet = 0;
			*used = need + 1;
			return 1;
		}
		}
	}
	detect_remember(d, frames, n);
	*used = n;
	return 0;
}

int detect_finish(struct detect *d)
{
	if (d->state != DET_CAPTURE)
		return 0;
	detect_emit(d, true);
	d->state = DET_HOLDOFF;
	return 1;
}

void detect_get_hit(const struct detect *d, struct detect_hit *hit)
{
	*hit = d->hit;
}

uint64_t detect_get_position(const struct detect *d)
{
	return d->pos;
}

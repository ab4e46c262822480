/*
 * level.c - the live level of every channel (see level.h).
 */
#include "level.h"

#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

struct level {
	size_t nch, per;		/* frames per bucket */
	double rate;
	/* the bucket being filled: the writer's own */
	float cur_lo[LEVEL_MAX_CHANNELS], cur_hi[LEVEL_MAX_CHANNELS];
	size_t cur_n;
	/* the ring, under mu */
	pthread_mutex_t mu;
	float lo[LEVEL_MAX_CHANNELS][LEVEL_POINTS], hi[LEVEL_MAX_CHANNELS][LEVEL_POINTS];
	size_t head, count;		/* next bucket to write; buckets held */
};

static void reset_bucket(struct level *l)
{
	for (size_t c = 0; c < l->nch; c++) {
		l->cur_lo[c] = INFINITY;
		l->cur_hi[c] = -INFINITY;
	}
	l->cur_n = 0;
}

int level_create(struct level **out, size_t nch, double rate)
{
	struct level *l;

	if (nch == 0 || nch > LEVEL_MAX_CHANNELS || !(rate >= LEVEL_POINTS))
		return -EINVAL;
	if ((l = calloc(1, sizeof(*l))) == NULL)
		return -ENOMEM;
	l->nch = nch;
	l->rate = rate;
	l->per = (size_t)(rate / LEVEL_POINTS);
	pthread_mutex_init(&l->mu, NULL);
	reset_bucket(l);
	*out = l;
	return 0;
}

void level_destroy(struct level *l)
{
	if (l == NULL)
		return;
	pthread_mutex_destroy(&l->mu);
	free(l);
}

void level_push(struct level *l, const float *frames, size_t n)
{
	size_t i = 0;

	while (i < n) {
		size_t take = l->per - l->cur_n < n - i ? l->per - l->cur_n : n - i;

		for (size_t k = i; k < i + take; k++)
			for (size_t c = 0; c < l->nch; c++) {
				float x = frames[k * l->nch + c];

				l->cur_lo[c] = x < l->cur_lo[c] ? x : l->cur_lo[c];
				l->cur_hi[c] = x > l->cur_hi[c] ? x : l->cur_hi[c];
			}
		i += take;
		if ((l->cur_n += take) < l->per)
			continue;
		pthread_mutex_lock(&l->mu);	/* a whole bucket into the ring */
		for (size_t c = 0; c < l->nch; c++) {
			l->lo[c][l->head] = l->cur_lo[c];
			l->hi[c][l->head] = l->cur_hi[c];
		}
		l->head = (l->head + 1) % LEVEL_POINTS;
		if (l->count < LEVEL_POINTS)
			l->count++;
		pthread_mutex_unlock(&l->mu);
		reset_bucket(l);
	}
}

void level_get(struct level *l, struct level_snapshot *out)
{
	pthread_mutex_lock(&l->mu);
	out->nch = l->nch;
	out->n = l->count;
	out->seconds = (double)(l->count * l->per) / l->rate;
	for (size_t c = 0; c < l->nch; c++) {
		float peak = 0;

		for (size_t b = 0; b < l->count; b++) {
			size_t at = (l->head + LEVEL_POINTS - l->count + b) % LEVEL_POINTS;

			out->lo[c][b] = l->lo[c][at];
			out->hi[c][b] = l->hi[c][at];
			peak = fmaxf(peak, fmaxf(fabsf(l->lo[c][at]), fabsf(l->hi[c][at])));
		}
		out->peak[c] = peak;
	}
	pthread_mutex_unlock(&l->mu);
}

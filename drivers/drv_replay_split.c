/*
 * drv_replay_split.c - a replay decoded on two threads (see drv_replay_int.h).
 *
 * The file is cut into chunks of REPLAY_SPLIT_BYTES of converted frames
 * (1.28 s of 2 channels at 51.2 kHz). Decoder 0 decodes chunks 0, 2, 4,
 * ... with the driver's own handle, decoder 1 chunks 1, 3, 5, ... with a
 * handle of its own on the same open file (a new description of it from
 * /proc/self/fd, so the two never share an offset). Each seeks to its
 * chunk (libsndfile's seeks are exact to the frame), decodes and converts
 * it into one of its two buffers, and goes on with the next while the
 * reader empties the other. The reader takes the chunks in stream order,
 * so the frames, and everything computed from them, are those of one
 * decoder in order; memory stays at four chunks whatever the length.
 *
 * One mutex and one condition variable: a chunk is FREE (the decoder may
 * fill it) or READY (the reader may empty it), and each side waits for
 * the state it needs. A failed decode (a truncated file, a NaN) ends its
 * chunk early with the error; the reader delivers the frames before it,
 * then logs the message and returns the error, as one decoder would.
 */
#include "drv_replay_int.h"
#include "log.h"
#include "thread.h"

#include <errno.h>
#include <fcntl.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

enum { FREE, READY };

struct chunk {
	float *data;			/* [chunk * nch] converted frames */
	size_t n;			/* frames in it */
	int state;			/* under mu */
	int err;			/* < 0: the decode failed after data[n - 1] */
	char msg[1400];			/* with err: the message to log */
};

struct decoder {
	struct replay_split *s;
	int id;				/* decodes the chunks id, id + 2, ... */
	SNDFILE *sf;			/* r->sf (decoder 0) or its own */
	float *raw;			/* [REPLAY_CHUNK * nfile] */
	struct chunk c[2];		/* chunk k in c[(k / 2) % 2] */
	pthread_t thread;
	bool started;
};

struct replay_split {
	struct replay *r;
	sf_count_t chunk, nchunks;
	pthread_mutex_t mu;
	pthread_cond_t cv;
	bool stop;			/* under mu */
	struct decoder d[2];
	sf_count_t next;		/* the reader's chunk */
	size_t off;			/* frames of it delivered */
};

sf_count_t replay_split_chunk(const struct replay *r)
{
	sf_count_t n = REPLAY_SPLIT_BYTES / (sf_count_t)(sizeof(float) * r->nch);

	n -= n % REPLAY_CHUNK;
	return n > REPLAY_CHUNK ? n : REPLAY_CHUNK;
}

/* Decode chunk k into c. */
static void decode_chunk(struct decoder *d, sf_count_t k, struct chunk *c)
{
	const struct replay *r = d->s->r;
	sf_count_t first = k * d->s->chunk, n = r->info.frames - first;

	if (n > d->s->chunk)
		n = d->s->chunk;
	c->n = 0;
	c->err = 0;
	if (sf_seek(d->sf, first, SEEK_SET) != first) {
		snprintf(c->msg, sizeof(c->msg), "%s: cannot seek to frame %lld of %lld: %s", r->path,
			 (long long)first, (long long)r->info.frames, sf_strerror(d->sf));
		c->err = -EIO;
		return;
	}
	while ((sf_count_t)c->n < n) {
		sf_count_t want = n - (sf_count_t)c->n;
		ssize_t got;

		if (want > REPLAY_CHUNK)
			want = REPLAY_CHUNK;
		got = replay_decode(r, d->sf, d->raw, c->data + c->n * r->nch,
				    first + (sf_count_t)c->n, want, c->msg, sizeof(c->msg));
		if (got < 0) {
			c->err = (int)got;
			return;
		}
		c->n += (size_t)got;
	}
}

static void *decoder_main(void *arg)
{
	struct decoder *d = arg;
	struct replay_split *s = d->s;

	for (sf_count_t k = d->id; k < s->nchunks; k += 2) {
		struct chunk *c = &d->c[(k / 2) % 2];
		bool stop;

		pthread_mutex_lock(&s->mu);
		while (c->state != FREE && !s->stop)
			pthread_cond_wait(&s->cv, &s->mu);
		stop = s->stop;
		pthread_mutex_unlock(&s->mu);
		if (stop)
			break;
		decode_chunk(d, k, c);
		pthread_mutex_lock(&s->mu);
		c->state = READY;
		pthread_cond_broadcast(&s->cv);
		pthread_mutex_unlock(&s->mu);
		if (c->err)
			break;
	}
	return NULL;
}

/* Decoder 1's own handle on the open file: a new description, not a dup. NULL if none. */
static SNDFILE *second_handle(const struct replay *r, int fd)
{
	char path[64];
	SF_INFO info = { 0 };
	SNDFILE *sf;
	int fd2;

	snprintf(path, sizeof(path), "/proc/self/fd/%d", fd);
	if ((fd2 = open(path, O_RDONLY | O_CLOEXEC)) < 0)
		return NULL;
	if ((sf = sf_open_fd(fd2, SFM_READ, &info, SF_TRUE)) == NULL) {
		close(fd2);
		return NULL;
	}
	if (info.frames != r->info.frames || info.channels != r->info.channels ||
	    info.format != r->info.format) {
		sf_close(sf);
		return NULL;
	}
	return sf;
}

int replay_split_create(struct replay_split **out, struct replay *r, int fd)
{
	struct replay_split *s = calloc(1, sizeof(*s));
	int rc = -ENOMEM;

	*out = NULL;
	if (s == NULL)
		return -ENOMEM;
	s->r = r;
	s->chunk = replay_split_chunk(r);
	s->nchunks = (r->info.frames + s->chunk - 1) / s->chunk;
	pthread_mutex_init(&s->mu, NULL);
	pthread_cond_init(&s->cv, NULL);
	for (int i = 0; i < 2; i++) {
		struct decoder *d = &s->d[i];

		d->s = s;
		d->id = i;
		if ((d->raw = malloc(sizeof(float) * REPLAY_CHUNK * r->nfile)) == NULL)
			goto fail;
		for (int k = 0; k < 2; k++)
			if ((d->c[k].data = malloc(sizeof(float) * (size_t)s->chunk * r->nch)) == NULL)
				goto fail;
	}
	s->d[0].sf = r->sf;
	if ((s->d[1].sf = second_handle(r, fd)) == NULL) {
		log_debug("%s: decoded on one thread (no second handle on the file)", r->path);
		replay_split_destroy(s);
		return 0;
	}
	for (int i = 0; i < 2; i++) {
		if ((rc = thread_start(&s->d[i].thread, decoder_main, &s->d[i])) < 0) {
			log_err("%s: cannot start a decoder thread: %s", r->path, strerror(-rc));
			goto fail;
		}
		s->d[i].started = true;
	}
	*out = s;
	return 0;
fail:
	replay_split_destroy(s);
	return rc;
}

ssize_t replay_split_read(struct replay *r, float *frames, size_t max_frames)
{
	struct replay_split *s = r->split;
	struct chunk *c;
	size_t n;

	if (s->next >= s->nchunks) {	/* all read: the memory goes before the run is stored */
		replay_split_destroy(s);
		r->split = NULL;
		return -ENODATA;
	}
	c = &s->d[s->next % 2].c[(s->next / 2) % 2];
	pthread_mutex_lock(&s->mu);
	while (c->state != READY)
		pthread_cond_wait(&s->cv, &s->mu);
	pthread_mutex_unlock(&s->mu);
	if (s->off == c->n && c->err) {
		log_err("%s", c->msg);
		return c->err;
	}
	n = c->n - s->off < max_frames ? c->n - s->off : max_frames;
	memcpy(frames, c->data + s->off * r->nch, sizeof(float) * n * r->nch);
	s->off += n;
	r->pos += (sf_count_t)n;
	if (s->off == c->n && !c->err) {	/* emptied: the decoder may fill it again */
		pthread_mutex_lock(&s->mu);
		c->state = FREE;
		pthread_cond_broadcast(&s->cv);
		pthread_mutex_unlock(&s->mu);
		s->next++;
		s->off = 0;
	}
	return (ssize_t)n;
}

void replay_split_destroy(struct replay_split *s)
{
	if (s == NULL)
		return;
	pthread_mutex_lock(&s->mu);
	s->stop = true;
	pthread_cond_broadcast(&s->cv);
	pthread_mutex_unlock(&s->mu);
	for (int i = 0; i < 2; i++) {
		struct decoder *d = &s->d[i];

		if (d->started)
			pthread_join(d->thread, NULL);
		if (i == 1 && d->sf)
			sf_close(d->sf);
		free(d->raw);
		for (int k = 0; k < 2; k++)
			free(d->c[k].data);
	}
	pthread_mutex_destroy(&s->mu);
	pthread_cond_destroy(&s->cv);
	free(s);
}

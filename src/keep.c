/*
 * keep.c - a run's hit records, compressed on the keeper thread (see keep.h).
 *
 * The slots are a ring: the processing thread fills slot head, the keeper
 * empties slot tail, both under one mutex; a full ring makes keep_put
 * wait on `room`, an empty one the keeper on `work`. The keeper alone
 * writes the file (write(2) at its end) and the index of offsets; the
 * processing thread reads them only after keep_flush, under the mutex.
 */
#include "keep.h"
#include "log.h"
#include "recblob.h"
#include "thread.h"
#include "vec.h"

#include <errno.h>
#include <pthread.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

struct slot {
	float *rec;			/* [nch * block] a record to encode */
	size_t blob_len;		/* > 0: rec holds a blob of this length instead */
};

struct span {
	uint64_t off;
	uint32_t len;
};

struct keep {
	size_t nch, block, max_blob;
	struct recblob_conv conv[RECBLOB_MAX_CHANNELS];
	bool has_conv;
	int fd;				/* the unnamed temporary file */
	FILE *tmp;			/* owns fd */
	pthread_t thread;
	bool started;
	pthread_mutex_t mu;
	pthread_cond_t work, room;
	struct slot slot[KEEP_SLOTS];
	size_t head, tail, queued;	/* under mu */
	bool stop;			/* under mu */
	int err;			/* the keeper's first error, under mu */
	/* the keeper's: written under mu, read by the processing thread after flush */
	struct span *idx;
	size_t nidx, cap;
	uint64_t bytes;
	long puts;			/* processing thread */
	/* the keeper's own */
	struct recblob *enc;
	uint8_t *out;			/* [max_blob] */
	/* the processing thread's own, after flush */
	struct recblob *dec;
	uint8_t *in;			/* [max_blob] */
};

/* Encode a slot (or take its blob) and append it. 0 or a negative errno (logged). */
static int keep_one(struct keep *k, struct slot *s)
{
	const uint8_t *blob = k->out;
	long len;
	struct span sp;

	if (s->blob_len) {
		blob = (const uint8_t *)s->rec;
		len = (long)s->blob_len;
	} else if ((len = recblob_encode(k->enc, s->rec, k->has_conv ? k->conv : NULL, k->out,
					 k->max_blob)) < 0) {
		return (int)len;
	}
	sp.off = k->bytes;
	sp.len = (uint32_t)len;
	for (size_t done = 0; done < (size_t)len;) {
		ssize_t w = write(k->fd, blob + done, (size_t)len - done);

		if (w < 0 && errno == EINTR)
			continue;
		if (w <= 0) {
			int err = w < 0 ? errno : ENOSPC;

			log_err("cannot keep a hit record in a temporary file: %s", strerror(err));
			return -err;
		}
		done += (size_t)w;
	}
	pthread_mutex_lock(&k->mu);
	if (vec_grow(&k->idx, &k->cap, k->nidx, sizeof(*k->idx), 1024) < 0) {
		pthread_mutex_unlock(&k->mu);
		log_err("cannot keep a hit record: out of memory");
		return -ENOMEM;
	}
	k->idx[k->nidx++] = sp;
	k->bytes += (uint64_t)len;
	pthread_mutex_unlock(&k->mu);
	return 0;
}

static void *keeper(void *arg)
{
	struct keep *k = arg;

	pthread_mutex_lock(&k->mu);
	for (;;) {
		struct slot *s;
		int rc;

		while (k->queued == 0 && !k->stop)
			pthread_cond_wait(&k->work, &k->mu);
		if (k->queued == 0)
			break;
		s = &k->slot[k->tail];
		pthread_mutex_unlock(&k->mu);
		rc = k->err ? 0 : keep_one(k, s);	/* after an error, only empty the ring */
		pthread_mutex_lock(&k->mu);
		if (rc < 0 && k->err == 0)
			k->err = rc;
		k->tail = (k->tail + 1) % KEEP_SLOTS;
		k->queued--;
		pthread_cond_broadcast(&k->room);
	}
	pthread_mutex_unlock(&k->mu);
	return NULL;
}

int keep_create(struct keep **out, size_t nch, size_t block, double rate,
		const struct recblob_conv *conv)
{
	struct keep *k;
	int rc;

	if ((k = calloc(1, sizeof(*k))) == NULL)
		return -ENOMEM;
	k->nch = nch;
	k->block = block;
	k->fd = -1;
	pthread_mutex_init(&k->mu, NULL);
	pthread_cond_init(&k->work, NULL);
	pthread_cond_init(&k->room, NULL);
	if (conv) {
		memcpy(k->conv, conv, sizeof(*conv) * nch);
		k->has_conv = true;
	}
	if ((rc = recblob_create(&k->enc, nch, block, rate)) < 0 ||
	    (rc = recblob_create(&k->dec, nch, block, rate)) < 0)
		goto fail;
	k->max_blob = recblob_max_bytes(k->enc);
	rc = -ENOMEM;
	if ((k->out = malloc(k->max_blob)) == NULL || (k->in = malloc(k->max_blob)) == NULL)
		goto fail;
	for (size_t i = 0; i < KEEP_SLOTS; i++)	/* a slot holds a record or a blob */
		if ((k->slot[i].rec = malloc(k->max_blob > sizeof(float) * nch * block ? k->max_blob
					     : sizeof(float) * nch * block)) == NULL)
			goto fail;
	if ((k->tmp = tmpfile()) == NULL) {
		rc = -errno;
		log_err("cannot create a temporary file for the hit records: %s", strerror(-rc));
		goto fail;
	}
	k->fd = fileno(k->tmp);
	if ((rc = thread_start(&k->thread, keeper, k)) < 0) {
		log_err("cannot start the thread that keeps the hit records: %s", strerror(-rc));
		goto fail;
	}
	k->started = true;
	*out = k;
	return 0;
fail:
	keep_destroy(k);
	return rc;
}

void keep_destroy(struct keep *k)
{
	if (k == NULL)
		return;
	if (k->started) {
		pthread_mutex_lock(&k->mu);
		k->stop = true;
		pthread_cond_signal(&k->work);
		pthread_mutex_unlock(&k->mu);
		pthread_join(k->thread, NULL);
	}
	if (k->tmp)
		fclose(k->tmp);
	for (size_t i = 0; i < KEEP_SLOTS; i++)
		free(k->slot[i].rec);
	recblob_destroy(k->enc);
	recblob_destroy(k->dec);
	free(k->out);
	free(k->in);
	free(k->idx);
	pthread_mutex_destroy(&k->mu);
	pthread_cond_destroy(&k->work);
	pthread_cond_destroy(&k->room);
	free(k);
}

/* Hand the slot at head to the keeper: copy n bytes of src, blob_len 0 for a record. */
static long put(struct keep *k, const void *src, size_t n, size_t blob_len)
{
	struct slot *s;
	int err;

	pthread_mutex_lock(&k->mu);
	while (k->queued == KEEP_SLOTS && k->err == 0)
		pthread_cond_wait(&k->room, &k->mu);
	if ((err = k->err) != 0) {
		pthread_mutex_unlock(&k->mu);
		return err;
	}
	s = &k->slot[k->head];
	pthread_mutex_unlock(&k->mu);
	memcpy(s->rec, src, n);		/* the keeper does not touch a slot past its tail */
	s->blob_len = blob_len;
	pthread_mutex_lock(&k->mu);
	k->head = (k->head + 1) % KEEP_SLOTS;
	k->queued++;
	pthread_cond_signal(&k->work);
	pthread_mutex_unlock(&k->mu);
	return k->puts++;
}

long keep_put(struct keep *k, const float *rec)
{
	return put(k, rec, sizeof(float) * k->nch * k->block, 0);
}

long keep_put_blob(struct keep *k, const void *blob, size_t len)
{
	if (len == 0 || len > k->max_blob) {
		log_err("a kept record of %zu bytes: not one of %zu channels of %zu frames", len,
			k->nch, k->block);
		return -EPROTO;
	}
	return put(k, blob, len, len);
}

int keep_flush(struct keep *k)
{
	int err;

	pthread_mutex_lock(&k->mu);
	while (k->queued > 0)
		pthread_cond_wait(&k->room, &k->mu);
	err = k->err;
	pthread_mutex_unlock(&k->mu);
	return err;
}

int keep_get(struct keep *k, long idx, const void **blob, size_t *len)
{
	struct span sp;
	ssize_t r;

	pthread_mutex_lock(&k->mu);
	if (idx < 0 || (size_t)idx >= k->nidx) {
		pthread_mutex_unlock(&k->mu);
		return -ENOENT;
	}
	sp = k->idx[idx];
	pthread_mutex_unlock(&k->mu);
	r = pread(k->fd, k->in, sp.len, (off_t)sp.off);
	if (r != (ssize_t)sp.len) {
		log_err("cannot read a hit record back: %s", r < 0 ? strerror(errno) : "short read");
		return -EIO;
	}
	*blob = k->in;
	*len = sp.len;
	return 0;
}

int keep_decode(struct keep *k, long idx, float *rec)
{
	const void *blob;
	size_t len;
	int rc;

	if ((rc = keep_get(k, idx, &blob, &len)) < 0)
		return rc;
	if (recblob_decode(k->dec, blob, len, rec) < 0) {
		log_err("a kept hit record does not decode (record %ld)", idx + 1);
		return -EIO;
	}
	return 0;
}

long keep_get_count(const struct keep *k)
{
	return k->puts;
}

uint64_t keep_get_bytes(struct keep *k)
{
	uint64_t b;

	pthread_mutex_lock(&k->mu);
	b = k->bytes;
	pthread_mutex_unlock(&k->mu);
	return b;
}

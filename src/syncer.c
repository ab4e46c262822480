/*
 * syncer.c - pushing the stored runs to the central store (see syncer.h).
 */
#include "syncer.h"
#include "log.h"
#include "pgstore.h"
#include "store.h"
#include "thread.h"

#include <errno.h>
#include <pthread.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define SYNC_BACKOFF_MS 1000		/* the first retry after a failure, doubled after each */
#define SYNC_BACKOFF_MAX_MS 30000

struct syncer {
	char db[1024], url[1024], stand[64];
	pthread_t thread;
	pthread_mutex_t mu;
	pthread_cond_t cv;
	bool kicked, stopping;		/* under mu */
};

/* One push: 0, or a negative errno (logged by what failed, quietly when quiet). */
static int push_once(struct syncer *s, bool quiet, struct pgstore_push_result *res)
{
	struct pgstore *p;
	struct store *st;
	int rc;

	memset(res, 0, sizeof(*res));
	if (quiet)
		log_set_thread_quiet(1);
	rc = store_open(&st, s->db, STORE_RO);
	if (rc == 0) {
		if ((rc = pgstore_open(&p, s->url)) == 0) {
			rc = pgstore_push(p, st, s->stand, res);
			pgstore_close(p);
		}
		store_close(st);
	}
	if (quiet)
		log_set_thread_quiet(0);
	return rc;
}

static void *loop(void *arg)
{
	struct syncer *s = arg;
	long backoff = 0;	/* ms; 0: no failure since the last push */
	bool down = false;

	pthread_mutex_lock(&s->mu);
	while (!s->stopping) {
		struct pgstore_push_result res;
		int rc;

		if (!s->kicked || backoff > 0) {
			struct timespec until;

			clock_gettime(CLOCK_REALTIME, &until);
			if (backoff > 0) {
				until.tv_sec += backoff / 1000;
				until.tv_nsec += (backoff % 1000) * 1000000L;
				if (until.tv_nsec >= 1000000000L)
					until.tv_sec++, until.tv_nsec -= 1000000000L;
				pthread_cond_timedwait(&s->cv, &s->mu, &until);
			} else {
				pthread_cond_wait(&s->cv, &s->mu);
			}
			if (s->stopping)
				break;
			if (!s->kicked && backoff == 0)
				continue;
		}
		s->kicked = false;
		pthread_mutex_unlock(&s->mu);
		rc = push_once(s, down, &res);
		pthread_mutex_lock(&s->mu);
		if (rc < 0) {
			if (!down)
				log_warn("sync: the central store cannot take the runs now; the local store has "
					 "them, and they go when it can (tried again from %d s on)",
					 SYNC_BACKOFF_MS / 1000);
			down = true;
			backoff = backoff ? backoff * 2 : SYNC_BACKOFF_MS;
			if (backoff > SYNC_BACKOFF_MAX_MS)
				backoff = SYNC_BACKOFF_MAX_MS;
			continue;
		}
		if (down || res.pushed)
			log_info("sync: %d run%s pushed to the central store%s", res.pushed,
				 res.pushed == 1 ? "" : "s", down ? " (reached again)" : "");
		down = false;
		backoff = 0;
	}
	pthread_mutex_unlock(&s->mu);
	return NULL;
}

int syncer_create(struct syncer **out, const char *db, const char *url, const char *stand)
{
	struct syncer *s = calloc(1, sizeof(*s));
	int rc;

	if (s == NULL)
		return -ENOMEM;
	snprintf(s->db, sizeof(s->db), "%s", db);
	snprintf(s->url, sizeof(s->url), "%s", url);
	snprintf(s->stand, sizeof(s->stand), "%s", stand ? stand : "");
	pthread_mutex_init(&s->mu, NULL);
	pthread_cond_init(&s->cv, NULL);
	s->kicked = true;	/* what is stored already goes first */
	if ((rc = thread_start(&s->thread, loop, s)) < 0) {
		pthread_cond_destroy(&s->cv);
		pthread_mutex_destroy(&s->mu);
		free(s);
		return rc;
	}
	*out = s;
	return 0;
}

void syncer_kick(struct syncer *s)
{
	if (s == NULL)
		return;
	pthread_mutex_lock(&s->mu);
	s->kicked = true;
	pthread_cond_signal(&s->cv);
	pthread_mutex_unlock(&s->mu);
}

void syncer_destroy(struct syncer *s)
{
	if (s == NULL)
		return;
	pthread_mutex_lock(&s->mu);
	s->stopping = true;
	pthread_cond_signal(&s->cv);
	pthread_mutex_unlock(&s->mu);
	pthread_join(s->thread, NULL);
	pthread_cond_destroy(&s->cv);
	pthread_mutex_destroy(&s->mu);
	free(s);
}

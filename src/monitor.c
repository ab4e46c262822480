/*
 * monitor.c - the idle level (see monitor.h).
 */
#include "monitor.h"

#include "cfg.h"
#include "drv.h"
#include "level.h"
#include "log.h"
#include "thread.h"

#include <errno.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MONITOR_CHUNK 1024	/* frames per read */

struct monitor {
	struct cfg cfg;
	struct drv *drv;
	struct level *level;
	float *frames;			/* [MONITOR_CHUNK * nch] */
	pthread_t thread;
	atomic_int quit;
	atomic_int failed;		/* the reading's errno, negative, once it gave up */
	pthread_mutex_t mu;		/* drv while it is replaced, why */
	char why[LOG_ERROR_MAX];
};

/* The recording ended: open it again from its start. 0 or a negative errno. */
static int rewind_file(struct monitor *m)
{
	struct drv *d;
	int rc;

	pthread_mutex_lock(&m->mu);	/* monitor_stop may stop it at the same time */
	drv_close(m->drv);
	m->drv = NULL;
	if ((rc = drv_open(&d, &m->cfg, true)) == 0)
		m->drv = d;
	pthread_mutex_unlock(&m->mu);
	return rc < 0 ? rc : drv_start(d);
}

static void *monitor_main(void *arg)
{
	struct monitor *m = arg;
	int rc = drv_start(m->drv);

	while (rc == 0 && !atomic_load(&m->quit)) {
		ssize_t got = drv_read(m->drv, m->frames, MONITOR_CHUNK);

		if (got > 0)
			level_push(m->level, m->frames, (size_t)got);
		else if (got == -ENODATA)
			rc = rewind_file(m);
		else if (got < 0 && got != -ENOTCONN)	/* lost: the driver reconnects as we ask */
			rc = (int)got;
	}
	if (rc < 0 && !atomic_load(&m->quit)) {
		pthread_mutex_lock(&m->mu);
		snprintf(m->why, sizeof(m->why), "%s", log_last_error()[0] ? log_last_error()
			 : strerror(-rc));
		pthread_mutex_unlock(&m->mu);
		atomic_store(&m->failed, rc);
	}
	return NULL;
}

int monitor_start(struct monitor **out, const struct cfg *c)
{
	struct monitor *m = calloc(1, sizeof(*m));
	int rc;

	if (m == NULL)
		return -ENOMEM;
	m->cfg = *c;
	pthread_mutex_init(&m->mu, NULL);
	if ((rc = drv_open(&m->drv, c, true)) < 0)
		goto fail;
	rc = level_create(&m->level, drv_get_channels(m->drv), drv_get_rate(m->drv));
	if (rc == 0 && (m->frames = calloc(MONITOR_CHUNK * drv_get_channels(m->drv),
					   sizeof(float))) == NULL)
		rc = -ENOMEM;
	if (rc == 0)
		rc = thread_start(&m->thread, monitor_main, m);
	if (rc == 0) {
		*out = m;
		return 0;
	}
fail:
	drv_close(m->drv);
	level_destroy(m->level);
	free(m->frames);
	pthread_mutex_destroy(&m->mu);
	free(m);
	return rc;
}

void monitor_stop(struct monitor *m)
{
	if (m == NULL)
		return;
	atomic_store(&m->quit, 1);
	pthread_mutex_lock(&m->mu);
	if (m->drv)
		drv_stop(m->drv);	/* cancels a blocked read */
	pthread_mutex_unlock(&m->mu);
	pthread_join(m->thread, NULL);
	drv_close(m->drv);
	level_destroy(m->level);
	free(m->frames);
	pthread_mutex_destroy(&m->mu);
	free(m);
}

int monitor_get_level(struct monitor *m, struct level_snapshot *out, char *why, size_t len)
{
	int rc = atomic_load(&m->failed);

	level_get(m->level, out);
	if (rc < 0) {
		pthread_mutex_lock(&m->mu);
		snprintf(why, len, "%s", m->why);
		pthread_mutex_unlock(&m->mu);
	}
	return rc;
}

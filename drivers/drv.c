/*
 * drv.c - driver registry and the thin calls in front of the ops tables.
 * The replay is built in; the live driver is the part "iio" (mod.h),
 * loaded by the first drv_open that names it.
 */
#include "drv.h"
#include "cfg.h"
#include "log.h"
#include "mod.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>

_Static_assert(DRV_MAX_CHANNELS == CFG_MAX_CHANNELS, "one channel limit");

/* The backends: built in, or the part that holds the table. */
static const struct {
	const char *name;
	const struct drv_ops *ops;	/* built in, or NULL: the part's */
	const char *symbol;
} drv_registry[] = {
	{ "replay", &drv_replay_ops, NULL },
	{ "iio", NULL, "drv_iio_ops" },
};

/* The backend named name into *ops: 0, -ENOENT (unknown, logged) or mod_get's error. */
static int find(const char *name, const struct drv_ops **ops)
{
	const void *t;
	int rc;

	for (size_t i = 0; i < sizeof(drv_registry) / sizeof(drv_registry[0]); i++) {
		if (strcmp(drv_registry[i].name, name) != 0)
			continue;
		if ((*ops = drv_registry[i].ops) == NULL) {
			if ((rc = mod_get(drv_registry[i].name, drv_registry[i].symbol, &t)) < 0)
				return rc;
			*ops = t;
		}
		return 0;
	}
	log_err("driver '%s' is unknown", name);
	return -ENOENT;
}

int drv_load(const char *name)
{
	const struct drv_ops *ops;

	return find(name, &ops);
}

int drv_open(struct drv **out, const struct cfg *c, bool realtime)
{
	const struct drv_ops *ops = NULL;
	struct drv *d;
	int rc;

	if ((rc = find(c->acq.driver, &ops)) < 0)
		return rc;
	d = calloc(1, sizeof(*d));
	if (d == NULL)
		return -ENOMEM;
	d->ops = ops;
	d->fd = -1;
	d->length = -1;
	d->nch = c->nch;
	d->realtime = realtime;
	rc = ops->open(d, c);
	if (rc < 0) {
		free(d);
		return rc;
	}
	*out = d;
	return 0;
}

int drv_start(struct drv *d)
{
	return d->ops->start(d);
}

ssize_t drv_read(struct drv *d, float *frames, size_t max_frames)
{
	return d->ops->read(d, frames, max_frames);
}

int drv_stop(struct drv *d)
{
	return d->ops->stop(d);
}

void drv_close(struct drv *d)
{
	if (d == NULL)
		return;
	d->ops->close(d);
	free(d);
}

double drv_get_rate(const struct drv *d)
{
	return d->rate;
}

size_t drv_get_channels(const struct drv *d)
{
	return d->nch;
}

const char *drv_get_source(const struct drv *d)
{
	return d->source;
}

int drv_get_fd(const struct drv *d)
{
	return d->fd;
}

const int32_t *drv_get_raw(const struct drv *d)
{
	return d->has_raw ? d->raw : NULL;
}

int drv_get_scale(const struct drv *d, size_t ch, double *vpc, double *offset)
{
	if (!d->has_raw || ch >= d->nch)
		return -ENOTSUP;
	*vpc = d->vpc[ch];
	*offset = d->offset[ch];
	return 0;
}

int64_t drv_get_length(const struct drv *d)
{
	return d->length;
}

int drv_get_conversion(const struct drv *d, size_t ch, struct drv_conversion *cv)
{
	if (!d->has_conv || ch >= d->nch)
		return -ENOTSUP;
	*cv = d->conv[ch];
	return 0;
}

unsigned drv_get_conversion_changes(const struct drv *d)
{
	return d->conversion_changes;
}

bool drv_is_incompatible(const struct drv *d)
{
	return atomic_load(&d->incompatible) != 0;
}

/*
 * drv.c - driver registry and the thin calls in front of the ops tables.
 */
#include "drv.h"
#include "cfg.h"
#include "log.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>

_Static_assert(DRV_MAX_CHANNELS == CFG_MAX_CHANNELS, "one channel limit");

static const struct drv_ops *const drv_registry[] = {
	&drv_replay_ops,
	&drv_iio_ops,
};

int drv_open(struct drv **out, const struct cfg *c, bool realtime)
{
	const struct drv_ops *ops = NULL;
	struct drv *d;
	int rc;

	for (size_t i = 0; i < sizeof(drv_registry) / sizeof(drv_registry[0]); i++)
		if (strcmp(drv_registry[i]->name, c->acq.driver) == 0)
			ops = drv_registry[i];
	if (ops == NULL) {
		log_err("driver '%s' is unknown", c->acq.driver);
		return -ENOENT;
	}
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

/*
 * drv_iio.c - live acquisition through libiio (0.24 API).
 *
 * This build carries no libiio backend yet: opening it reports so plainly
 * instead of pretending to acquire. Replay (drv_replay.c) is unaffected.
 */
#include "drv.h"
#include "log.h"

#include <errno.h>

static int iio_open(struct drv *d, const struct cfg *c)
{
	(void)d;
	(void)c;
	log_err("driver 'iio': live acquisition is not compiled in to this build");
	return -ENOTSUP;
}

static int iio_nop(struct drv *d)
{
	(void)d;
	return -ENOTSUP;
}

static ssize_t iio_read(struct drv *d, float *frames, size_t max_frames)
{
	(void)d;
	(void)frames;
	(void)max_frames;
	return -ENOTSUP;
}

static void iio_close(struct drv *d)
{
	(void)d;
}

const struct drv_ops drv_iio_ops = {
	.name = "iio",
	.open = iio_open,
	.start = iio_nop,
	.read = iio_read,
	.stop = iio_nop,
	.close = iio_close,
};

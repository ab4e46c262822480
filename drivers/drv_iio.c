/*
 * drv_iio.c - live acquisition through libiio (0.24 API).
 *
 * The only file that includes <iio.h>. It opens the context of
 * [acquisition] uri (a copy of the string: 0.24 writes into it), sets the
 * timeout before any buffer exists (a later call leaves refills on the 5 s
 * default), finds [acquisition] device and each configured channel as the
 * input scan channel voltageN (N = its index), writes sampling_frequency
 * and reads it back (drivers round: a rate the device did not take is an
 * error that lists the ones it can do), reads scale and offset, and
 * converts every scan format libiio describes with iio_channel_convert:
 * volts = (raw + offset) * scale / 1000 (the IIO ABI's millivolts), then
 * physical units through the sensitivity. Blocking refills; on any error
 * the buffer is cancelled before it is destroyed. SIGPIPE must be ignored
 * by the program (0.24's network backend sends without MSG_NOSIGNAL).
 * Reconnection is the caller's business: read reports the error.
 *
 * Built with WITH_IIO=0, opening it reports "not compiled in".
 */
#include "drv.h"
#include "cfg.h"
#include "log.h"

#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#if WITH_IIO
#include <iio.h>

#define IIO_SAMPLES 4096	/* frames per buffer refill */
#define IIO_TIMEOUT_MS 2000

struct iiodrv {
	struct iio_context *ctx;
	struct iio_device *dev;
	struct iio_buffer *buf;
	struct iio_channel *ch[CFG_MAX_CHANNELS];
	double offset[CFG_MAX_CHANNELS];	/* raw counts */
	double gain[CFG_MAX_CHANNELS];		/* scale [mV/LSB] / 1000 * units per volt */
	size_t pending;				/* frames of the last refill not delivered yet */
	size_t done;				/* frames of it delivered */
};

static int iio_err(const char *what, const char *name, int err)
{
	char msg[128];

	if (err < 0)
		err = -err;
	if (err == 0)
		err = EIO;
	iio_strerror(err, msg, sizeof(msg));
	log_err("iio: %s %s: %s", what, name, msg);
	return -err;
}

static void iiod_close(struct drv *d)
{
	struct iiodrv *p = d->priv;

	if (p == NULL)
		return;
	if (p->buf) {
		iio_buffer_cancel(p->buf);
		iio_buffer_destroy(p->buf);
	}
	if (p->ctx)
		iio_context_destroy(p->ctx);
	free(p);
	d->priv = NULL;
}

static int iiod_open(struct drv *d, const struct cfg *c)
{
	struct iiodrv *p;
	char *uri, avail[512] = "";
	long long rate = 0;
	int rc;

	if (c->acq.device[0] == '\0') {
		log_err("iio: [acquisition] device: needed with driver = iio (a device name or id)");
		return -EINVAL;
	}
	p = calloc(1, sizeof(*p));
	if (p == NULL)
		return -ENOMEM;
	d->priv = p;
	snprintf(d->source, sizeof(d->source), "%s", c->acq.uri);
	uri = strdup(c->acq.uri);	/* 0.24 overwrites the ':' of ip:host:port */
	if (uri == NULL) {
		rc = -ENOMEM;
		goto fail;
	}
	p->ctx = iio_create_context_from_uri(uri);
	rc = errno;
	free(uri);
	if (p->ctx == NULL) {
		rc = iio_err("cannot open context", c->acq.uri, rc);
		goto fail;
	}
	if ((rc = iio_context_set_timeout(p->ctx, IIO_TIMEOUT_MS)) < 0) {
		rc = iio_err("cannot set the timeout of", c->acq.uri, rc);
		goto fail;
	}
	p->dev = iio_context_find_device(p->ctx, c->acq.device);
	if (p->dev == NULL) {
		log_err("iio: %s: no device '%s'", c->acq.uri, c->acq.device);
		rc = -ENODEV;
		goto fail;
	}
	/* the rate: write it, read back what the device chose */
	if ((rc = iio_device_attr_write_longlong(p->dev, "sampling_frequency",
						 (long long)c->acq.sample_rate)) < 0) {
		rc = iio_err("cannot set sampling_frequency of", c->acq.device, rc);
		goto fail;
	}
	if ((rc = iio_device_attr_read_longlong(p->dev, "sampling_frequency", &rate)) < 0) {
		rc = iio_err("cannot read sampling_frequency of", c->acq.device, rc);
		goto fail;
	}
	if ((double)rate != c->acq.sample_rate) {
		if (iio_device_attr_read(p->dev, "sampling_frequency_available", avail, sizeof(avail)) < 0)
			snprintf(avail, sizeof(avail), "(not listed)");
		log_err("iio: %s: cannot sample at %g Hz ([acquisition] sample_rate): it took %lld Hz; "
			"it can do %s", c->acq.device, c->acq.sample_rate, rate, avail);
		rc = -EINVAL;
		goto fail;
	}
	d->rate = (double)rate;
	for (size_t i = 0; i < c->nch; i++) {
		char id[32];
		double scale = 0, offset = 0;

		snprintf(id, sizeof(id), "voltage%d", c->ch[i].index);
		p->ch[i] = iio_device_find_channel(p->dev, id, false);
		if (p->ch[i] == NULL || !iio_channel_is_scan_element(p->ch[i])) {
			log_err("iio: %s: [channel %s] index = %d: no input scan channel %s",
				c->acq.device, c->ch[i].name, c->ch[i].index, id);
			rc = -ENODEV;
			goto fail;
		}
		if ((rc = iio_channel_attr_read_double(p->ch[i], "scale", &scale)) < 0) {
			rc = iio_err("cannot read the scale of", id, rc);
			goto fail;
		}
		if (iio_channel_attr_read_double(p->ch[i], "offset", &offset) < 0)
			offset = 0;	/* optional in the ABI */
		p->offset[i] = offset;
		p->gain[i] = scale / 1000.0 * cfg_channel_units_per_volt(&c->ch[i]);
		iio_channel_enable(p->ch[i]);
	}
	return 0;
fail:
	iiod_close(d);
	return rc;
}

static int iiod_start(struct drv *d)
{
	struct iiodrv *p = d->priv;

	p->buf = iio_device_create_buffer(p->dev, IIO_SAMPLES, false);
	if (p->buf == NULL)
		return iio_err("cannot create a buffer on", d->source, errno);
	return 0;
}

static ssize_t iiod_read(struct drv *d, float *frames, size_t max_frames)
{
	struct iiodrv *p = d->priv;
	size_t n;

	if (p->pending == 0) {
		ssize_t got = iio_buffer_refill(p->buf);

		if (got < 0)
			return iio_err("refill failed on", d->source, (int)got);
		p->pending = (size_t)got / (size_t)iio_buffer_step(p->buf);
		p->done = 0;
		if (p->pending == 0)
			return 0;
	}
	n = p->pending < max_frames ? p->pending : max_frames;
	for (size_t c = 0; c < d->nch; c++) {
		const char *src = (const char *)iio_buffer_first(p->buf, p->ch[c]) +
				  p->done * (size_t)iio_buffer_step(p->buf);

		for (size_t k = 0; k < n; k++, src += iio_buffer_step(p->buf)) {
			int32_t raw = 0;

			iio_channel_convert(p->ch[c], &raw, src);
			frames[k * d->nch + c] = (float)(((double)raw + p->offset[c]) * p->gain[c]);
		}
	}
	p->pending -= n;
	p->done += n;
	return (ssize_t)n;
}

static int iiod_stop(struct drv *d)
{
	struct iiodrv *p = d->priv;

	if (p && p->buf)
		iio_buffer_cancel(p->buf);	/* thread-safe: a blocked refill returns */
	return 0;
}

const struct drv_ops drv_iio_ops = {
	.name = "iio",
	.open = iiod_open,
	.start = iiod_start,
	.read = iiod_read,
	.stop = iiod_stop,
	.close = iiod_close,
};

#else /* !WITH_IIO */

static int iiod_open(struct drv *d, const struct cfg *c)
{
	(void)d;
	(void)c;
	log_err("driver 'iio': not compiled in (build with WITH_IIO=1 and libiio-dev)");
	return -ENOTSUP;
}

static int iiod_nop(struct drv *d)
{
	(void)d;
	return -ENOTSUP;
}

static ssize_t iiod_read(struct drv *d, float *frames, size_t max_frames)
{
	(void)d;
	(void)frames;
	(void)max_frames;
	return -ENOTSUP;
}

static void iiod_close(struct drv *d)
{
	(void)d;
}

const struct drv_ops drv_iio_ops = {
	.name = "iio",
	.open = iiod_open,
	.start = iiod_nop,
	.read = iiod_read,
	.stop = iiod_nop,
	.close = iiod_close,
};
#endif

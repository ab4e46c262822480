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
 * volts = (raw + offset) * scale / 1000 (the IIO ABI's millivolts); each
 * frame value is those volts as a fraction of [acquisition] range_v, as a
 * float, times range_v * units per volt, as a float: replay's arithmetic,
 * so a device whose counts span range_v over 2^23 gives exactly the frames
 * of a 24-bit file of the same counts. Blocking refills. SIGPIPE must be ignored by the program
 * (0.24's network backend sends without MSG_NOSIGNAL).
 *
 * A refill that fails (a dropped connection, a stalled device, -EPIPE or
 * -ETIMEDOUT) loses the device: the buffer is cancelled before it is
 * destroyed (else destroy blocks another timeout), the context is closed,
 * and read returns -ENOTCONN until a reconnection, tried from read after a
 * backoff of 200 ms doubling to 2 s, succeeds; it re-applies every setting,
 * because the device may have rebooted. stop may run on another thread: a
 * mutex keeps it from cancelling a buffer that read is replacing.
 *
 * libiio writes its own errors to stderr. Destroying a buffer this driver
 * cancelled makes it say "ERROR: READ LINE: -9" (and READ INTEGER), about a
 * socket it was told to drop: the teardown runs with stderr into a pipe,
 * and those two lines are dropped; whatever else was written meanwhile, by
 * libiio or by another thread's log, is written on, a line at a time.
 *
 * Built with WITH_IIO=0, opening it reports "not compiled in".
 */
#include "drv.h"
#include "cfg.h"
#include "log.h"
#include "thread.h"

#include <errno.h>
#include <fcntl.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#if WITH_IIO
#include <iio.h>

#define IIO_SAMPLES DRV_REFILL_FRAMES
#define IIO_TIMEOUT_MS 2000
#define IIO_BACKOFF_MS 200	/* first reconnection delay, doubled after each failure */
#define IIO_BACKOFF_MAX_MS 2000
#define IIO_NAP_MS 100		/* read blocks at most this long while the device is lost */

struct iiodrv {
	/* the settings, copied at open: a reconnection applies them again */
	char uri[256], device[64];	/* as in struct cfg */
	double rate;
	size_t nch;
	int index[CFG_MAX_CHANNELS];
	char name[CFG_MAX_CHANNELS][CFG_NAME_MAX];
	double range;				/* [V] range_v */
	float gain[CFG_MAX_CHANNELS];		/* range_v * physical units per volt */

	pthread_mutex_t mu;			/* buf against stop's cancel */
	atomic_bool stopping;			/* set by stop (any thread), read by read */
	atomic_bool hushed;			/* stop's cancel opened a hush window */
	struct iio_context *ctx;
	struct iio_device *dev;
	struct iio_buffer *buf;
	struct iio_channel *ch[CFG_MAX_CHANNELS];
	size_t pending;				/* frames of the last refill not delivered yet */
	size_t done;				/* frames of it delivered */
	int32_t raw[IIO_SAMPLES * CFG_MAX_CHANNELS];	/* counts of the last read */

	bool lost;				/* no device: reconnecting */
	long backoff_ms;
	struct timespec retry_at;
	unsigned reconnects;
	struct ctx_job *job;			/* a context being created, or NULL */
	char why[384];				/* why the device does not fit, as last found */
	char why_logged[384];			/* the last such reason logged */
};

/* A libiio error, logged (at debug on a reconnection, whose failures are expected). */
static int iio_err(bool quiet, const char *what, const char *name, int err)
{
	char msg[128];

	if (err < 0)
		err = -err;
	if (err == 0)
		err = EIO;
	iio_strerror(err, msg, sizeof(msg));
	if (quiet)
		log_debug("iio: %s %s: %s", what, name, msg);
	else
		log_err("iio: %s %s: %s", what, name, msg);
	return -err;
}

/*
 * The device does not fit the configuration: logged at open; on a
 * reconnection kept in p->why, which reconnect logs once. Returns -err.
 */
static int misfit(struct iiodrv *p, bool quiet, int err, const char *fmt, ...)
{
	va_list ap;

	va_start(ap, fmt);
	vsnprintf(p->why, sizeof(p->why), fmt, ap);
	va_end(ap);
	if (!quiet)
		log_err("iio: %s", p->why);
	return -err;
}

/* ---- a context created on a thread that can be abandoned ---------------- */

enum { JOB_RUNNING, JOB_DONE, JOB_ABANDONED };

/*
 * iio_create_context_from_uri cannot be cancelled, and a host that accepts
 * and never answers holds it for libiio's 5 s default: a reconnection runs
 * it on a thread of its own, which a stop leaves behind. Whoever sees the
 * other side finished frees the job: the reader takes a done job, the
 * thread frees an abandoned one (and the context it got).
 */
struct ctx_job {
	atomic_int state;
	char uri[256];			/* a copy: 0.24 writes into it */
	struct iio_context *ctx;	/* the result, or NULL */
	int err;			/* errno of a failure */
};

static void *job_main(void *arg)
{
	struct ctx_job *j = arg;
	int expect = JOB_RUNNING;

	j->ctx = iio_create_context_from_uri(j->uri);
	j->err = j->ctx ? 0 : (errno ? errno : EIO);
	if (!atomic_compare_exchange_strong(&j->state, &expect, JOB_DONE)) {
		if (j->ctx)
			iio_context_destroy(j->ctx);	/* abandoned: nobody takes it */
		free(j);
	}
	return NULL;
}

static int job_start(struct iiodrv *p)
{
	struct ctx_job *j = calloc(1, sizeof(*j));
	pthread_t t;
	int rc;

	if (j == NULL)
		return -ENOMEM;
	snprintf(j->uri, sizeof(j->uri), "%s", p->uri);
	atomic_init(&j->state, JOB_RUNNING);
	if ((rc = thread_start(&t, job_main, j)) < 0) {
		free(j);
		return rc;
	}
	pthread_detach(t);
	p->job = j;
	return 0;
}

/* Leave a running job to its thread, or free a finished one. */
static void job_abandon(struct iiodrv *p)
{
	struct ctx_job *j = p->job;
	int expect = JOB_RUNNING;

	if (j == NULL)
		return;
	p->job = NULL;
	if (!atomic_compare_exchange_strong(&j->state, &expect, JOB_ABANDONED)) {
		if (j->ctx)
			iio_context_destroy(j->ctx);
		free(j);
	}
}

/*
 * Wait at most ms for the job, less when stopping. 1: still running; 0:
 * done, its context now p->ctx; or the -errno of its failure.
 */
static int job_wait(struct iiodrv *p, long ms)
{
	struct timespec step = { 0, 10 * 1000000L };
	struct ctx_job *j = p->job;
	int rc;

	for (long t = 0; atomic_load(&j->state) == JOB_RUNNING; t += 10) {
		if (t >= ms || atomic_load(&p->stopping))
			return 1;
		nanosleep(&step, NULL);
	}
	p->ctx = j->ctx;
	rc = -j->err;
	p->job = NULL;
	free(j);
	return rc;
}

/* ---- libiio's words about what we cancelled ------------------------------- */

/*
 * While a window is open (from a cancel to the end of what it stops), the
 * process's stderr goes into a pipe. Windows nest across drivers and
 * threads; the last to close puts stderr back and writes on what came.
 */
static struct {
	pthread_mutex_t mu;
	int depth, saved, rd;	/* open windows; the real stderr; the pipe's read end */
} hush = { PTHREAD_MUTEX_INITIALIZER, 0, -1, -1 };

static void hush_open(void)
{
	int fd[2];

	pthread_mutex_lock(&hush.mu);
	if (hush.depth++ == 0) {
		hush.saved = fcntl(STDERR_FILENO, F_DUPFD_CLOEXEC, 3);
		hush.rd = -1;
		if (hush.saved >= 0 && pipe2(fd, O_CLOEXEC) == 0) {
			/* room for what other threads log meanwhile: they never wait on us */
			(void)fcntl(fd[0], F_SETPIPE_SZ, 1 << 20);
			if (dup2(fd[1], STDERR_FILENO) >= 0)
				hush.rd = fd[0];
			else
				close(fd[0]);
			close(fd[1]);
		}
	}
	pthread_mutex_unlock(&hush.mu);
}

/* Whether a line libiio wrote is about the socket this driver cancelled. */
static bool hush_benign(const char *line, size_t len)
{
	static const char *const said[] = { "ERROR: READ LINE: -9", "ERROR: READ INTEGER: -9" };

	for (size_t i = 0; i < sizeof(said) / sizeof(said[0]); i++)
		if (len == strlen(said[i]) && memcmp(line, said[i], len) == 0)
			return true;
	return false;
}

/* Write on what the pipe holds, a line at a time, but the benign lines; to its end. */
static void hush_drain(int rd)
{
	char buf[8192];
	size_t have = 0;
	ssize_t n;

	while ((n = read(rd, buf + have, sizeof(buf) - have)) != 0) {
		char *nl, *line = buf;

		if (n < 0 && errno == EINTR)
			continue;
		if (n < 0)
			break;
		have += (size_t)n;
		while ((nl = memchr(line, '\n', have - (size_t)(line - buf))) != NULL) {
			size_t len = (size_t)(nl - line);

			if (!hush_benign(line, len) && write(STDERR_FILENO, line, len + 1) < 0)
				return;
			line = nl + 1;
		}
		have -= (size_t)(line - buf);
		memmove(buf, line, have);
		if (have == sizeof(buf)) {	/* a line longer than the buffer: as it is */
			if (write(STDERR_FILENO, buf, have) < 0)
				return;
			have = 0;
		}
	}
	if (have > 0 && write(STDERR_FILENO, buf, have) < 0)
		return;
}

static void hush_close(void)
{
	pthread_mutex_lock(&hush.mu);
	if (hush.depth > 0 && --hush.depth == 0) {
		if (hush.saved >= 0) {
			dup2(hush.saved, STDERR_FILENO);	/* the pipe's last write end goes */
			close(hush.saved);
		}
		if (hush.rd >= 0) {
			hush_drain(hush.rd);
			close(hush.rd);
		}
		hush.saved = hush.rd = -1;
	}
	pthread_mutex_unlock(&hush.mu);
}

/* The window a cancel by stop opened, closed once (by read, or at disconnect). */
static void hush_after_cancel(struct iiodrv *p)
{
	if (atomic_exchange(&p->hushed, false))
		hush_close();
}

/* Close the buffer and the context; the settings stay. */
static void disconnect(struct iiodrv *p)
{
	hush_open();
	pthread_mutex_lock(&p->mu);
	if (p->buf) {
		iio_buffer_cancel(p->buf);	/* else destroy waits out the timeout on a dead link */
		iio_buffer_destroy(p->buf);
		p->buf = NULL;
	}
	pthread_mutex_unlock(&p->mu);
	job_abandon(p);
	if (p->ctx)
		iio_context_destroy(p->ctx);
	hush_close();
	hush_after_cancel(p);
	p->ctx = NULL;
	p->dev = NULL;
	p->pending = p->done = 0;
}

/* The rate: write it, read back what the device chose. 0 or -errno. */
static int apply_rate(struct iiodrv *p, bool quiet)
{
	char avail[512] = "";
	long long rate = 0;
	int rc;

	if ((rc = iio_device_attr_write_longlong(p->dev, "sampling_frequency", (long long)p->rate)) < 0)
		return iio_err(quiet, "cannot set sampling_frequency of", p->device, rc);
	if ((rc = iio_device_attr_read_longlong(p->dev, "sampling_frequency", &rate)) < 0)
		return iio_err(quiet, "cannot read sampling_frequency of", p->device, rc);
	if ((double)rate == p->rate)
		return 0;
	if (iio_device_attr_read(p->dev, "sampling_frequency_available", avail, sizeof(avail)) < 0)
		snprintf(avail, sizeof(avail), "(not listed)");
	return misfit(p, quiet, EINVAL, "%s: cannot sample at %g Hz ([acquisition] sample_rate): "
		      "it took %lld Hz; it can do %s", p->device, p->rate, rate, avail);
}

/*
 * Apply every setting to the open context p->ctx: timeout, device, rate,
 * channels, and their scale and offset into d->vpc and d->offset (counted
 * in d->conversion_changes when a reconnection finds others). Disconnects
 * on failure. 0, -ENODEV or -EINVAL (does not fit), or another -errno.
 */
static int apply_settings(struct drv *d, bool quiet)
{
	struct iiodrv *p = d->priv;
	double vpc[CFG_MAX_CHANNELS], off[CFG_MAX_CHANNELS];
	bool changed = false;
	int rc;

	if ((rc = iio_context_set_timeout(p->ctx, IIO_TIMEOUT_MS)) < 0) {
		rc = iio_err(quiet, "cannot set the timeout of", p->uri, rc);
		goto fail;
	}
	p->dev = iio_context_find_device(p->ctx, p->device);
	if (p->dev == NULL) {
		rc = misfit(p, quiet, ENODEV, "%s: no device '%s'", p->uri, p->device);
		goto fail;
	}
	if ((rc = apply_rate(p, quiet)) < 0)
		goto fail;
	for (size_t i = 0; i < p->nch; i++) {
		char id[32];
		double scale = 0;

		snprintf(id, sizeof(id), "voltage%d", p->index[i]);
		p->ch[i] = iio_device_find_channel(p->dev, id, false);
		if (p->ch[i] == NULL || !iio_channel_is_scan_element(p->ch[i])) {
			rc = misfit(p, quiet, ENODEV, "%s: [channel %s] index = %d: no input scan channel %s",
				    p->device, p->name[i], p->index[i], id);
			goto fail;
		}
		if ((rc = iio_channel_attr_read_double(p->ch[i], "scale", &scale)) < 0) {
			rc = iio_err(quiet, "cannot read the scale of", id, rc);
			goto fail;
		}
		if (iio_channel_attr_read_double(p->ch[i], "offset", &off[i]) < 0)
			off[i] = 0;	/* optional in the ABI */
		vpc[i] = scale / 1000.0;	/* the ABI's millivolts per count */
		if (p->reconnects && (d->vpc[i] != vpc[i] || d->offset[i] != off[i])) {
			log_warn("iio: %s: %s: the conversion changed across the reconnection: "
				 "%.17g V + %.17g counts per count before, %.17g V + %.17g now",
				 p->device, id, d->vpc[i], d->offset[i], vpc[i], off[i]);
			changed = true;
		}
	}
	for (size_t i = 0; i < p->nch; i++) {	/* all or nothing */
		d->vpc[i] = vpc[i];
		d->offset[i] = off[i];
		iio_channel_enable(p->ch[i]);
	}
	if (changed)
		d->conversion_changes++;
	return 0;
fail:
	disconnect(p);
	return rc;
}

/* Open the context and apply every setting (at open: blocking). 0 or -errno. */
static int connect_device(struct drv *d)
{
	struct iiodrv *p = d->priv;
	char *uri;
	int rc;

	uri = strdup(p->uri);	/* 0.24 overwrites the ':' of ip:host:port */
	if (uri == NULL)
		return -ENOMEM;
	p->ctx = iio_create_context_from_uri(uri);
	rc = errno;
	free(uri);
	if (p->ctx == NULL)
		return iio_err(false, "cannot open context", p->uri, rc);
	return apply_settings(d, false);
}

/* Create the buffer (unless stopped). 0 or -errno. */
static int create_buffer(struct drv *d, bool quiet)
{
	struct iiodrv *p = d->priv;
	int rc = 0;

	pthread_mutex_lock(&p->mu);
	if (atomic_load(&p->stopping))
		rc = -ECANCELED;
	else if ((p->buf = iio_device_create_buffer(p->dev, IIO_SAMPLES, false)) == NULL)
		rc = iio_err(quiet, "cannot create a buffer on", d->source, errno);
	pthread_mutex_unlock(&p->mu);
	return rc;
}

static void iiod_close(struct drv *d)
{
	struct iiodrv *p = d->priv;

	if (p == NULL)
		return;
	disconnect(p);
	pthread_mutex_destroy(&p->mu);
	free(p);
	d->priv = NULL;
}

static int iiod_open(struct drv *d, const struct cfg *c)
{
	struct iiodrv *p;
	int rc;

	if (c->acq.device[0] == '\0') {
		log_err("iio: [acquisition] device: needed with driver = iio (a device name or id)");
		return -EINVAL;
	}
	p = calloc(1, sizeof(*p));
	if (p == NULL)
		return -ENOMEM;
	pthread_mutex_init(&p->mu, NULL);
	d->priv = p;
	snprintf(d->source, sizeof(d->source), "%s", c->acq.uri);
	snprintf(p->uri, sizeof(p->uri), "%s", c->acq.uri);
	snprintf(p->device, sizeof(p->device), "%s", c->acq.device);
	p->rate = c->acq.sample_rate;
	p->range = c->acq.range_v;
	p->nch = c->nch;
	for (size_t i = 0; i < c->nch; i++) {
		p->index[i] = c->ch[i].index;
		snprintf(p->name[i], sizeof(p->name[i]), "%s", c->ch[i].name);
		p->gain[i] = (float)(c->acq.range_v * cfg_channel_units_per_volt(&c->ch[i]));
	}
	p->backoff_ms = IIO_BACKOFF_MS;
	if ((rc = connect_device(d)) < 0) {
		iiod_close(d);
		return rc;
	}
	d->rate = p->rate;
	d->has_raw = true;
	d->has_conv = true;
	for (size_t i = 0; i < c->nch; i++)
		d->conv[i] = (struct drv_conversion){ d->offset[i], d->vpc[i], p->range, p->gain[i] };
	d->raw = p->raw;
	return 0;
}

static int iiod_start(struct drv *d)
{
	return create_buffer(d, false);
}

static void add_ms(struct timespec *t, long ms)
{
	clock_gettime(CLOCK_MONOTONIC, t);
	t->tv_sec += ms / 1000;
	t->tv_nsec += (ms % 1000) * 1000000L;
	if (t->tv_nsec >= 1000000000L) {
		t->tv_sec++;
		t->tv_nsec -= 1000000000L;
	}
}

/* The device is gone: close everything, retry after the backoff. */
static void lose(struct drv *d, int err)
{
	struct iiodrv *p = d->priv;
	char msg[128];

	iio_strerror(err < 0 ? -err : err, msg, sizeof(msg));
	log_warn("iio: %s: device lost (%s); reconnecting", d->source, msg);
	disconnect(p);
	p->lost = true;
	p->backoff_ms = IIO_BACKOFF_MS;
	add_ms(&p->retry_at, p->backoff_ms);
}

/* Nap until the next attempt is due, at most IIO_NAP_MS. Whether it is due. */
static bool due(struct iiodrv *p)
{
	struct timespec now, nap = { 0, IIO_NAP_MS * 1000000L };
	long left;

	clock_gettime(CLOCK_MONOTONIC, &now);
	left = (p->retry_at.tv_sec - now.tv_sec) * 1000L + (p->retry_at.tv_nsec - now.tv_nsec) / 1000000L;
	if (left <= 0)
		return true;
	if (left < IIO_NAP_MS)
		nap.tv_nsec = left * 1000000L;
	nanosleep(&nap, NULL);
	return false;
}

/* A failed attempt: back off; a device that answers but does not fit is said once. */
static void attempt_failed(struct drv *d, int rc)
{
	struct iiodrv *p = d->priv;
	bool misfits = rc == -ENODEV || rc == -EINVAL;

	if (misfits && strcmp(p->why, p->why_logged) != 0) {
		log_err("iio: %s: the device answers but does not fit the configuration (%s): "
			"device_incompatible; still trying every %d s", d->source, p->why,
			IIO_BACKOFF_MAX_MS / 1000);
		snprintf(p->why_logged, sizeof(p->why_logged), "%s", p->why);
	}
	atomic_store(&d->incompatible, misfits);
	p->backoff_ms = p->backoff_ms * 2 > IIO_BACKOFF_MAX_MS ? IIO_BACKOFF_MAX_MS : p->backoff_ms * 2;
	add_ms(&p->retry_at, p->backoff_ms);
	log_debug("iio: %s: reconnection failed (%s); next try in %ld ms", d->source,
		  strerror(-rc), p->backoff_ms);
}

/*
 * One step of a reconnection: start an attempt when its time has come (the
 * context is created on a job thread), or wait a little for the one going
 * on; at most about IIO_NAP_MS. 0 when connected, else -ENOTCONN.
 */
static int reconnect(struct drv *d)
{
	struct iiodrv *p = d->priv;
	int rc;

	if (p->job == NULL) {
		if (!due(p))
			return -ENOTCONN;
		p->reconnects++;
		if ((rc = job_start(p)) < 0) {
			attempt_failed(d, rc);
			return -ENOTCONN;
		}
	}
	if ((rc = job_wait(p, IIO_NAP_MS)) == 1)
		return -ENOTCONN;
	if (rc == 0 && (rc = apply_settings(d, true)) == 0 && (rc = create_buffer(d, true)) < 0)
		disconnect(p);
	if (rc < 0) {
		attempt_failed(d, rc);
		return -ENOTCONN;
	}
	p->lost = false;
	atomic_store(&d->incompatible, 0);
	p->why_logged[0] = '\0';
	log_info("iio: %s: reconnected; settings applied again", d->source);
	return 0;
}

static ssize_t iiod_read(struct drv *d, float *frames, size_t max_frames)
{
	struct iiodrv *p = d->priv;
	size_t n, step;

	if (p->lost && reconnect(d) < 0)
		return -ENOTCONN;
	if (p->pending == 0) {
		ssize_t got = iio_buffer_refill(p->buf);

		hush_after_cancel(p);
		if (got < 0 && atomic_load(&p->stopping))
			return -ECANCELED;	/* stop cancelled the refill */
		if (got < 0) {
			lose(d, (int)got);
			return -ENOTCONN;
		}
		p->pending = (size_t)got / (size_t)iio_buffer_step(p->buf);
		p->done = 0;
		if (p->pending == 0)
			return 0;
	}
	n = p->pending < max_frames ? p->pending : max_frames;
	step = (size_t)iio_buffer_step(p->buf);
	for (size_t c = 0; c < d->nch; c++) {
		const char *src = (const char *)iio_buffer_first(p->buf, p->ch[c]) + p->done * step;
		double vpc = d->vpc[c], off = d->offset[c], range = p->range;
		float gain = p->gain[c];

		for (size_t k = 0; k < n; k++, src += step) {
			int32_t raw = 0;

			iio_channel_convert(p->ch[c], &raw, src);
			p->raw[k * d->nch + c] = raw;
			frames[k * d->nch + c] = (float)(((double)raw + off) * vpc / range) * gain;
		}
	}
	p->pending -= n;
	p->done += n;
	return (ssize_t)n;
}

static int iiod_stop(struct drv *d)
{
	struct iiodrv *p = d->priv;

	if (p == NULL)
		return 0;
	pthread_mutex_lock(&p->mu);
	atomic_store(&p->stopping, true);
	if (p->buf) {
		if (!atomic_exchange(&p->hushed, true))
			hush_open();	/* until the refill it ends has returned */
		iio_buffer_cancel(p->buf);	/* thread-safe: a blocked refill returns */
	}
	pthread_mutex_unlock(&p->mu);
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

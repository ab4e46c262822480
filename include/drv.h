/*
 * drv.h - the driver layer: one interface in front of every data source.
 *
 * A driver delivers interleaved frames of the configured channels, in the
 * order of cfg->ch[], already converted to physical units (m/s^2 or N): the
 * backend applies the PCM scaling, range and sensitivity, so the pipeline
 * never knows whether data came from a file or a device. Backends are a
 * const ops table plus private state, chosen by [acquisition] driver.
 * It does not detect, buffer or analyse anything.
 *
 * Data contract of read: returns the number of frames written (> 0), 0 when
 * no data is ready yet, -ENODATA at the end of a recording, -ENOTCONN while
 * a live device is lost (logged once; the backend reconnects with capped
 * backoff, re-applying every setting, as long as read is called: the frames
 * before the loss and after the return are not contiguous), or another
 * negative errno on failure (already logged with the file or device name).
 * Frames are never dropped or reordered by a backend.
 *
 * A live backend also keeps the raw counts of the frames it last returned
 * (drv_get_raw), with their conversion to volts (drv_get_scale), so a
 * session can be recorded exactly as the device delivered it. A
 * reconnection that finds another conversion (scale or offset) counts it
 * (drv_get_conversion_changes): the counts before and after it are not on
 * one scale. A device that answers but no longer fits the configuration (a
 * channel, the device or the rate missing) is flagged incompatible
 * (drv_is_incompatible) while the backend keeps trying.
 *
 * Threads: drv_open, drv_close and drv_get_* from the thread that owns the
 * run; drv_start and drv_read from the acquisition thread only; drv_stop
 * from any thread, while read blocks (it cancels a blocked read: iio's
 * buffer cancel is thread-safe, not signal-safe, so never from a handler).
 */
#ifndef IMPACTD_DRV_H
#define IMPACTD_DRV_H

#include <stdatomic.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <sys/types.h>

#define DRV_MAX_CHANNELS 16	/* = CFG_MAX_CHANNELS */
#define DRV_REFILL_FRAMES 4096	/* frames a live device delivers per buffer refill; a
				   real-time replay delivers as many, when they are due */

struct cfg;
struct drv;

/*
 * How a backend made a channel's values from integer counts: value =
 * (float)(((double)count + offset) * vpc / range) * gain, the last multiply
 * in float (drv_get_conversion).
 */
struct drv_conversion {
	double offset, vpc, range;
	float gain;
};

struct drv_ops {
	const char *name;				/* "replay", "iio" */
	int     (*open)(struct drv *d, const struct cfg *c);
	int     (*start)(struct drv *d);
	ssize_t (*read)(struct drv *d, float *frames, size_t max_frames);
	int     (*stop)(struct drv *d);
	void    (*close)(struct drv *d);		/* frees d->priv */
};

/* For backends only: the core uses the functions below. */
struct drv {
	const struct drv_ops *ops;
	void *priv;			/* backend state */
	double rate;			/* [Hz], set by open */
	size_t nch;			/* channels per frame = cfg->nch */
	bool realtime;			/* pace delivery at rate (replay) */
	char source[1024];		/* file path or device URI, for messages and the store */
	int fd;				/* the open file a backend reads (replay), or -1 */
	bool has_raw;			/* the backend delivers counts (raw, vpc, offset) */
	const int32_t *raw;		/* counts of the last read [n * nch] */
	double vpc[DRV_MAX_CHANNELS];			/* volts per count, per channel (with raw) */
	double offset[DRV_MAX_CHANNELS];		/* counts added before scaling, per channel (with raw) */
	int64_t length;			/* frames the source holds (replay), or -1 */
	bool has_conv;			/* the frames are counts through conv[] */
	struct drv_conversion conv[DRV_MAX_CHANNELS];	/* as open found it */
	unsigned conversion_changes;	/* reconnections that changed vpc or offset (acquisition thread) */
	atomic_int incompatible;	/* the device answers but does not fit the configuration */
};

/* Backends (drivers/drv_*.c): the replay built in, iio the part of that name (mod.h). */
extern const struct drv_ops drv_replay_ops;
extern const struct drv_ops drv_iio_ops;

/*
 * Load the backend named name ("replay", "iio"), as drv_open does first:
 * 0, -ENOENT (unknown) or -ELIBACC (its part not loadable), logged.
 */
int drv_load(const char *name);
/*
 * Open the backend named by c->acq.driver. realtime: pace at the sample rate.
 * On success *out owns the driver; free it with drv_close. On failure *out is
 * untouched and the error was logged. Returns 0 or a negative errno
 * (-ENOTSUP for a backend that is not compiled in, -ELIBACC for one whose
 * part is not installed).
 */
int drv_open(struct drv **out, const struct cfg *c, bool realtime);
/* Start delivering data. Returns 0 or a negative errno. */
int drv_start(struct drv *d);
/*
 * Read up to max_frames frames into frames [size: max_frames * nch floats].
 * Blocks at most about 100 ms. Return convention: see the contract above.
 */
ssize_t drv_read(struct drv *d, float *frames, size_t max_frames);
/* Stop delivering data. Returns 0 or a negative errno. */
int drv_stop(struct drv *d);
/* Close and free. NULL is a no-op. */
void drv_close(struct drv *d);

double drv_get_rate(const struct drv *d);		/* [Hz] */
size_t drv_get_channels(const struct drv *d);		/* frames' channel count */
const char *drv_get_source(const struct drv *d);	/* borrowed, lives as long as d */
/*
 * The open file the backend decodes (replay), or -1: borrowed, valid until
 * drv_close. Read it with pread only (the decoder owns its offset), so what
 * is hashed is the file that is analysed, even if its path is replaced.
 */
int drv_get_fd(const struct drv *d);
/*
 * The raw counts of the frames the last successful drv_read returned
 * [size: n * nch, interleaved like the frames], or NULL when the backend has
 * none (replay). Borrowed: valid until the next drv_read.
 */
const int32_t *drv_get_raw(const struct drv *d);
/*
 * Channel ch's conversion of its counts: volts = (count + *offset) * *vpc.
 * Returns 0, or -ENOTSUP when the backend has no counts.
 */
int drv_get_scale(const struct drv *d, size_t ch, double *vpc, double *offset);
/* Frames the source holds (a file), or -1 (a device). */
int64_t drv_get_length(const struct drv *d);
/*
 * Channel ch's values as counts through *cv, as drv_open found them (a
 * 24-bit or 16-bit file, an impactd recording, a device). 0, or -ENOTSUP
 * when the values are no counts (a float file). A later conversion
 * change is not followed: drv_get_conversion_changes counts it.
 */
int drv_get_conversion(const struct drv *d, size_t ch, struct drv_conversion *cv);
/*
 * How many reconnections so far found another conversion than the one
 * before them (0 for replay). Acquisition thread only (drv_read updates it).
 */
unsigned drv_get_conversion_changes(const struct drv *d);
/*
 * Whether the device last reached answers but does not fit the
 * configuration (a missing channel or device, another rate): the backend
 * logs why once and keeps retrying. Any thread.
 */
bool drv_is_incompatible(const struct drv *d);

#endif

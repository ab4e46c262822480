/*
 * cfg.h - the configuration: embedded defaults, INI files, validation.
 *
 * cfg owns the meaning of every configuration key: its type, its range and
 * its default. It parses INI text with libinih, checks every value once and
 * reports the first problem as "FILE:LINE: [section] key: what is wrong".
 * It does not open devices or files named by the configuration; it only
 * checks relations it can see (an fmax above Nyquist, a pretrigger longer
 * than the block, a trigger on a channel that does not exist).
 *
 * Invariant: a struct cfg that cfg_load/cfg_defaults/cfg_finish returned 0
 * for is complete and valid; later stages never re-validate user values.
 */
#ifndef IMPACTD_CFG_H
#define IMPACTD_CFG_H

#include <stddef.h>

#include "wheel.h"

#define CFG_MAX_CHANNELS 16
#define CFG_NAME_MAX 32
#define CFG_PATH_MAX 1024

#define CFG_MAX_SAMPLES (1u << 23)	/* channels x block of one record, at most */
#define CFG_BYTES_PER_SAMPLE 48		/* about what the pipeline keeps per sample of a record */

#define CFG_G0 9.80665		/* standard gravity [m/s^2], for mV/g */

enum cfg_chan_kind {
	CFG_CHAN_ACCEL,		/* accelerometer, m/s^2, sensitivity in mV/g */
	CFG_CHAN_FORCE,		/* instrumented hammer, N, sensitivity in mV/N */
};

enum cfg_window {
	CFG_WIN_RECT,		/* no window */
	CFG_WIN_EXP,		/* exponential on responses (and force), end value exp_end */
};

struct cfg_channel {
	char name[CFG_NAME_MAX];	/* free name: radial, axial, force, ... */
	int index;			/* column in the file / scan index on the device */
	enum cfg_chan_kind kind;
	double sensitivity;		/* mV/g (accel) or mV/N (force) */
	int line;			/* config line of its section (0 = default) */
};


struct cfg {
	char origin[CFG_PATH_MAX];	/* file the values came from, or "<defaults>" */

	struct {
		char driver[CFG_NAME_MAX];	/* "replay" or "iio" */
		char file[CFG_PATH_MAX];	/* replay: recording to read ("" = from the command line) */
		double sample_rate;		/* [Hz] expected of the file / asked of the device */
		double range_v;			/* [V] PCM full scale +-1.0 maps to +-range_v */
		int decoders;			/* replay as fast as it goes: decoder threads, 1 or 2 */
		char uri[256];			/* iio: context URI */
		char device[64];		/* iio: device name or id */
	} acq;

	size_t nch;				/* number of configured channels, >= 1 */
	struct cfg_channel ch[CFG_MAX_CHANNELS];	/* in pipeline order */

	struct {
		char channel[CFG_NAME_MAX];	/* trigger channel name */
		int ch;				/* its position in ch[] (resolved) */
		double level;			/* [m/s^2 or N], rising |x| crossing */
		double pretrigger;		/* [s] kept before the crossing */
		double holdoff;			/* [s] minimum time between two triggers */
	} trig;

	struct {
		size_t block;			/* record and FFT length [frames] */
		int averages;			/* accepted hits per run; 0 = all in the file */
		enum cfg_window window;
		double exp_end;			/* exponential window value at the last sample, (0, 1] */
		double force_window;		/* [s] unity part of the force window after the trigger */
		double fmin, fmax;		/* [Hz] peak search band */
		double peak_prominence_db;	/* [dB] minimum prominence of a peak/antiresonance */
	} an;

	struct {
		char db[CFG_PATH_MAX];		/* SQLite database path */
		int keep_records;		/* store every hit's raw record (for reprocessing) */
		char stand[64];			/* the test stand's name in a workshop ("" = the host name) */
	} store;

	struct {
		char url[CFG_PATH_MAX];		/* the central store a daemon pushes each run to, "" = none */
	} sync;

	struct wheel_params wheel;		/* [wheel]: the ring model (wheel.h) */

	struct {
		char socket[CFG_PATH_MAX];	/* control socket path */
		char socket_group[CFG_NAME_MAX];/* its group ("" = the daemon's) */
		char http[64];			/* the page: "HOST:PORT", or "off" */
		char www[CFG_PATH_MAX];		/* the page's files, "" = none installed */
		int store_on_term;		/* SIGTERM mid-session: store it (1) or discard it (0) */
		int record;			/* write each session's raw stream to record_dir */
		char record_dir[CFG_PATH_MAX];
	} daemon;

	int force_ch;				/* position of the force channel in ch[], or -1 */
	int set_line[64];			/* private: line each scalar key was set on (0 = default) */
};

/*
 * Fill c with the embedded defaults (2 accelerometers radial=0, axial=1 at
 * 10 mV/g, +-5 V, trigger on radial). Always returns 0.
 */
int cfg_defaults(struct cfg *c);

/*
 * Defaults, then the INI file at path on top, then validation.
 * Returns 0, -ENOENT/-EACCES if the file cannot be read, or -EINVAL after
 * logging "path:line: ..." for the first bad entry. c is undefined on error.
 */
int cfg_load(struct cfg *c, const char *path);

/*
 * The file at path (the embedded defaults when path is NULL), then each of
 * sets [nsets] on top (cfg_set). Returns 0 or a negative errno (logged).
 */
int cfg_build(struct cfg *c, const char *path, const char *const *sets, size_t nsets);

/*
 * A path from the command line (what: "--db", "--socket", "--replay")
 * into the field dst [size: len] of a configuration. 0, or -EINVAL
 * (logged, naming what) when it is empty or longer.
 */
int cfg_put_path(char *dst, size_t len, const char *path, const char *what);

/*
 * The same from INI text (a stored snapshot); origin names it in messages.
 * Returns 0, -EINVAL (logged) or -ENOMEM.
 */
int cfg_load_text(struct cfg *c, const char *text, const char *origin);

/*
 * Apply one "section.key=value" override on top of c (for --set), then
 * validate. "channel NAME.key" addresses a channel. Returns 0 or -EINVAL
 * (logged, naming the override).
 */
int cfg_set(struct cfg *c, const char *assignment);

/*
 * Re-validate c and resolve derived fields (trigger channel, force channel).
 * Returns 0 or -EINVAL (logged).
 */
int cfg_finish(struct cfg *c);

/*
 * Check c against this system, as a daemon would start with it: the
 * [daemon] socket_group exists. Returns 0 or -EINVAL (logged with the
 * file and line).
 */
int cfg_check_system(const struct cfg *c);

/*
 * Whether a daemon session can run with c, as far as the file alone says:
 * the replay driver needs a file, and records nothing (a replay is its own
 * recording); the iio driver needs a device. Returns 0, or -ENODATA (logged with the file, line and key).
 * The device's side (its channels, its rate) needs the device: drv_open.
 */
int cfg_check_session(const struct cfg *c);

/*
 * Write c as INI text that cfg_load reads back into an equal configuration.
 * buf: output [size: len]. Returns the length written (excluding NUL), or
 * -ENOSPC if len is too small.
 */
int cfg_format(const struct cfg *c, char *buf, size_t len);

/* Physical units per volt of channel i: (m/s^2)/V or N/V. */
double cfg_channel_units_per_volt(const struct cfg_channel *ch);

/* Unit string of a channel: "m/s^2" or "N". */
const char *cfg_channel_unit(const struct cfg_channel *ch);

/* Position of the channel named name in c->ch[], or -1. */
int cfg_find_channel(const struct cfg *c, const char *name);

/*
 * The i-th key of the key table: its section and name (static strings).
 * Returns 0, or -ENOENT past the last. Any thread.
 */
int cfg_key(size_t i, const char **section, const char **name);

/* Name of a window type: "rect" or "exponential". */
const char *cfg_window_name(enum cfg_window w);

#endif

/*
 * store.h - the SQLite store of runs: hits, spectra, peaks, provenance.
 *
 * store is the only module that speaks SQL. It creates and migrates the
 * schema (PRAGMA user_version, application_id 'IMPD'), prepares every
 * statement once at open, writes a run inside one BEGIN IMMEDIATE
 * transaction and reads runs back for the command line. It does not compute
 * anything it stores.
 *
 * Invariant: a run is visible to readers only after store_commit_run; an
 * error, store_abort_run or a crash at any point leaves the database as it
 * was before store_begin_run (WAL journal, one transaction per run).
 *
 * Threads: a struct store belongs to the thread that opened it (its
 * prepared statements are not shared); two threads, or two processes,
 * each open their own, and SQLite's locking keeps them apart.
 */
#ifndef IMPACTD_STORE_H
#define IMPACTD_STORE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "schema.h"

#define STORE_SCHEMA_VERSION SCHEMA_VERSION

struct store;

/*
 * STORE_SCRATCH: read-write, a new file only this process uses (a
 * temporary copy): no journal, no syncing, no reference checks (its rows
 * come whole from a checked store), one lock for all; the caller removes
 * the file after store_close.
 */
enum store_mode { STORE_RW, STORE_RO, STORE_SCRATCH };

struct store_run {
	int64_t id;			/* set by store_begin_run / read back */
	int64_t parent_id;		/* 0 = none */
	char wheel[128];
	char started_at[32];		/* ISO 8601 UTC: the measurement's start; store_begin_run: now when empty */
	char stored_at[32];		/* ISO 8601 UTC: when it was stored, set by store_begin_run */
	char source[1024];		/* file replayed, or device URI */
	char source_sha256[65];		/* hex, "" if unknown */
	double sample_rate;		/* [Hz] */
	int64_t block;			/* frames per record */
	int64_t frames;			/* frames in the stream */
	char window[16];		/* rect | exponential */
	double exp_decay;		/* [1/s] decay actually applied, 0 for rect */
	double force_window;		/* [s], 0 without force channel */
	int64_t averages_target;	/* 0 = all */
	int64_t accepted, rejected;	/* hit counts (rejected includes not_used) */
	const char *config;		/* INI snapshot (borrowed on write; NULL on read) */
	char program_version[64];
	char operator_[256];		/* a session's operator, "" = none (stored as NULL) */
	char notes[256];		/* a session's notes, "" = none (stored as NULL) */
	char recording[1024];		/* the session's raw recording, "" = none (NULL) */
	char uuid[37];			/* its identity across stores; store_begin_run makes it when "" */
	char stand[64];			/* the stand that measured it, "" = unknown (NULL) */
};

struct store_channel {
	int position;			/* order in the run */
	char name[32];
	int file_index;			/* column / scan index */
	bool force;			/* force (N) or acceleration (m/s^2) */
	double sensitivity;		/* mV/N or mV/g */
	double noise_floor;		/* amplitude noise floor [unit/Hz], NaN if unknown */
};

struct store_hit {
	int index;			/* 1-based, in stream order */
	int64_t sample_index;		/* trigger frame from the first frame */
	double time_s;			/* [s] */
	bool accepted;
	const char *reason;		/* NULL when accepted; double_hit, overload, truncated,
					 * not_used, data_gap, operator */
	double double_hit_ratio;	/* the QC ratio, NaN when not computed */
	double second_hit_ms;		/* the second impact's delay [ms], NaN when none */
	double double_hit_score;	/* the double-hit test's statistic (> 1: double), NaN */
	const char *overrode;		/* the automatic verdict an operator overrode ("accepted",
					 * a reason), NULL when not overridden */
	size_t nch;
	const double *peak;		/* [nch] max |x| per channel, physical units; NULL if truncated */
};

#define STORE_MAX_HIT_CHANNELS 16	/* = CFG_MAX_CHANNELS */

struct store_peak {
	const char *channel;
	bool antiresonance;
	double frequency_hz;
	double level_db;
	double damping_ratio;		/* NaN = null */
	double coherence;		/* NaN = null */
	double prominence_db;
};

#define STORE_MODE_CHANNELS 16	/* a mode's shape: channels at most */

/* A mode fitted to a run (fit.h): its shape on each channel fitted, in the run's order. */
struct store_fit_mode {
	int n;				/* 1-based, by frequency */
	double frequency_hz;		/* undamped natural frequency */
	double damping_ratio;
	int stable_orders;		/* model orders running it was stable over */
	double mpc;			/* modal phase collinearity, NaN = null */
	char source[8];			/* "h1" (a hammer's FRFs) or "spectra" (the records) */
	size_t nshape;
	struct {
		char channel[32];
		double magnitude, phase_deg;	/* normalised: the largest 1 at 0 deg */
	} shape[STORE_MODE_CHANNELS];
};

/* A pole of the stabilisation chart; status: new, frequency, damping or stable. */
struct store_pole {
	int order;
	double frequency_hz, damping_ratio;
	char status[12];
};

/* A natural frequency the wheel model predicts for the run's wheel. */
struct store_prediction {
	bool axial;			/* axial, else radial */
	int n;				/* mode number */
	bool hub;			/* radial first mode coupled with the hub (model ring_hub) */
	bool torsion;			/* axial: the torsion branch, else bending */
	double frequency_hz;
};

/*
 * Open (RW: create and migrate) the database at path. RO opens read-only and
 * refuses a database it did not create. Returns 0, or -ENOENT, -EACCES,
 * -EPROTO (foreign or newer file), -EIO; logged with the path.
 */
int store_open(struct store **out, const char *path, enum store_mode mode);
/* NULL is a no-op; rolls back a run still open. */
void store_close(struct store *st);

/*
 * Can a run be written into the database at path now? Opens it read-write
 * (a new file is made, and removed again), checks its schema and takes the
 * write lock for a moment, waiting at most 500 ms for another writer.
 * Returns 0, or a negative errno (logged, naming path): -EACCES read-only,
 * -EPROTO not an impactd database this program can write, -EBUSY locked.
 */
int store_probe(const char *path);

/* What store_import did. */
struct store_import_result {
	int imported, skipped;		/* runs copied; runs the store already had */
	int64_t first_id, last_id;	/* the new ids of the first and last copied (0: none) */
};

/*
 * Copy every run of the impactd database at path (a daemon's spill file,
 * persist.h) into st (RW), each with a new id and all its rows, in one
 * transaction: all of them or none. A run st already holds (the same
 * wheel, start, source, frames and configuration) is skipped, so a second
 * import copies nothing. path is only read. Returns the number of runs
 * copied, or a negative errno (logged with the file): -EPROTO for a file
 * that is not an impactd database of st's schema version.
 */
int store_import(struct store *st, const char *path, struct store_import_result *res);

/*
 * Begin a run (BEGIN IMMEDIATE + INSERT). r->id is set. Returns 0 or <0.
 * Every store_add_* until store_commit_run belongs to this run.
 */
int store_begin_run(struct store *st, struct store_run *r);
int store_add_channel(struct store *st, int64_t run, const struct store_channel *c);
/* Hit, with per-channel peaks named by channel positions 0..nch-1. */
int store_add_hit(struct store *st, int64_t run, const struct store_hit *h);
/*
 * One spectrum of a quantity (acceleration_spectrum, accelerance_h1, ...) in
 * `unit` ("(m/s^2)/Hz", ...): bins 0..nb-1 at k*df [Hz]. mag [size: nb]; phase_deg and
 * coherence [size: nb] or NULL (stored as null). A bin whose magnitude is
 * not finite is not stored (the quantity is undefined there).
 */
int store_add_spectrum(struct store *st, int64_t run, const char *channel, const char *quantity,
		       const char *unit, size_t nb, double df, const double *mag,
		       const double *phase_deg, const double *coherence);
int store_add_peak(struct store *st, int64_t run, const struct store_peak *p);
int store_add_prediction(struct store *st, int64_t run, const struct store_prediction *p);
/* A fitted mode with its shapes (channels named as the run's). */
int store_add_mode(struct store *st, int64_t run, const struct store_fit_mode *m);
/* How well the modes fit channel's data: 1 - |data - model|^2 / |data|^2. */
int store_add_mode_fit(struct store *st, int64_t run, const char *channel, double fit);
/* One pole of the stabilisation chart. */
int store_add_pole(struct store *st, int64_t run, const struct store_pole *p);
/*
 * The raw record of a hit, every channel, as one blob (recblob.h) of len
 * bytes (borrowed during the call), and the record's first frame.
 */
int store_add_record(struct store *st, int64_t run, int hit, int64_t start_frame,
		     const void *blob, size_t len);
/*
 * Read that record's blob back into buf [size: cap], its length into *len.
 * Returns 0, -ENOENT if none, or -EPROTO if it is longer than cap (logged).
 */
int store_get_record(struct store *st, int64_t run, int hit, int64_t *start_frame, void *buf,
		     size_t cap, size_t *len);
/* Set the final hit counts and commit. Returns 0 or <0 (then rolled back). */
/*
 * A discontinuity of the stream before frame sample_index (idx: 1-based);
 * kind: "device_lost" or "overrun". Returns 0 or a negative errno.
 */
int store_add_gap(struct store *st, int64_t run, int idx, int64_t sample_index, const char *kind);
int store_commit_run(struct store *st, int64_t run, int64_t accepted, int64_t rejected);
/* Gaps stored with run. Returns the count or a negative errno. */
int store_get_gap_count(struct store *st, int64_t run);
/* Roll back the open run. */
void store_abort_run(struct store *st);

/* ---- reading ---------------------------------------------------------- */

/* Callbacks return 0 to go on, non-zero to stop (returned by the iterator). */
typedef int (*store_run_cb)(void *ctx, const struct store_run *r);
typedef int (*store_hit_cb)(void *ctx, const struct store_hit *h);
typedef int (*store_peak_cb)(void *ctx, const struct store_peak *p);
typedef int (*store_line_cb)(void *ctx, double f, double mag, double phase_deg, double coherence);
typedef int (*store_prediction_cb)(void *ctx, const struct store_prediction *p);
typedef int (*store_mode_cb)(void *ctx, const struct store_fit_mode *m);
typedef int (*store_mode_fit_cb)(void *ctx, const char *channel, double fit);
typedef int (*store_pole_cb)(void *ctx, const struct store_pole *p);
typedef int (*store_spectrum_cb)(void *ctx, const char *channel, const char *quantity,
				 const char *unit, double df_hz);

/* Which runs store_foreach_run visits; a NULL field does not filter. */
struct store_filter {
	const char *wheel;		/* equal */
	const char *since, *until;	/* started_at within, ISO 8601 UTC, inclusive */
	const char *source;		/* a substring of the source */
};

/*
 * Runs in the order they were stored (then by id), filtered by f (NULL:
 * all). Returns 0, the callback's non-zero value, or <0.
 */
int store_foreach_run(struct store *st, const struct store_filter *f, store_run_cb cb, void *ctx);
/* One run; -ENOENT (logged: "no run N in the database") if there is none. r->config is NULL. */
int store_get_run(struct store *st, int64_t id, struct store_run *r);
/* The run's configuration snapshot: copied into buf [size: len]; -ENOENT (logged) without the run. */
int store_get_config(struct store *st, int64_t id, char *buf, size_t len);
/* Channels of a run, in order; returns the count (<= max) or <0. */
int store_get_channels(struct store *st, int64_t run, struct store_channel *out, size_t max);
/* Hits of a run, each with its channels' peaks (NULL: none stored, a truncated hit). */
int store_foreach_hit(struct store *st, int64_t run, store_hit_cb cb, void *ctx);
/* Peaks of a run, by channel then frequency; channel NULL = all. */
int store_foreach_peak(struct store *st, int64_t run, const char *channel, store_peak_cb cb,
		       void *ctx);
/* Lines of one spectrum with flo <= f <= fhi; NaN phase/coherence = null. */
int store_foreach_line(struct store *st, int64_t run, const char *channel, const char *quantity,
		       double flo, double fhi, store_line_cb cb, void *ctx);
/* Predictions of a run: radial first, by frequency. */
int store_foreach_prediction(struct store *st, int64_t run, store_prediction_cb cb, void *ctx);
/* The modes of a run, by frequency, each with its shapes. */
int store_foreach_mode(struct store *st, int64_t run, store_mode_cb cb, void *ctx);
/* The modes' fit figure per channel, in the run's channel order. */
int store_foreach_mode_fit(struct store *st, int64_t run, store_mode_fit_cb cb, void *ctx);
/* The stabilisation chart of a run, by order then frequency. */
int store_foreach_pole(struct store *st, int64_t run, store_pole_cb cb, void *ctx);
/* The spectra of a run (channel, quantity, unit, bin spacing), by channel. */
int store_foreach_spectrum(struct store *st, int64_t run, store_spectrum_cb cb, void *ctx);
/* ---- changes to stored runs (store_edit.c) ---- */

#define STORE_MAX_CHILDREN 32	/* reprocessed runs named in a refused delete */

/*
 * Delete run id and everything of it, in one transaction. Refused while
 * runs reprocessed from it exist: -EEXIST, their ids in children [<=
 * STORE_MAX_CHILDREN], *nchildren their count. -ENOENT (logged) without
 * the run. 0 when deleted.
 */
int store_delete_run(struct store *st, int64_t id, int64_t *children, size_t *nchildren);
/*
 * Set run id's field ("wheel" or "notes") to value (notes "": none), the
 * value it replaces kept in run_edits, in one transaction. 0, -ENOENT
 * (logged), -EINVAL for another field.
 */
int store_annotate_run(struct store *st, int64_t id, const char *field, const char *value);
/* One change of a stored run: when, which field, from what to what ("" = none). */
struct store_edit {
	char at[32], field[16], old_value[256], new_value[256];
};
typedef int (*store_edit_cb)(void *ctx, const struct store_edit *e);
/* The changes of a run, oldest first. */
int store_foreach_edit(struct store *st, int64_t run, store_edit_cb cb, void *ctx);

/* Whether a spectrum (run, channel, quantity) exists: 1, 0, or <0. */
int store_has_spectrum(struct store *st, int64_t run, const char *channel, const char *quantity);

/* ---- rows as they are: runs copied to and from another engine (pgstore.h) --- */

enum store_vtype { STORE_V_NULL, STORE_V_INT, STORE_V_REAL, STORE_V_TEXT, STORE_V_BLOB };

/* One value of a row. p [len]: TEXT (NUL-terminated too) or BLOB, borrowed (see each call). */
struct store_value {
	enum store_vtype type;
	int64_t i;
	double d;
	const void *p;
	size_t len;
};

#define STORE_MAX_COLUMNS 32
#define STORE_MAX_TABLES 24

/* A table that holds a run's rows, as the schema declares it. */
struct store_table {
	int index;				/* in store_tables' list */
	char name[32];
	int ncols;
	char col[STORE_MAX_COLUMNS][32];
	enum store_vtype decl[STORE_MAX_COLUMNS];	/* each column's declared type */
	int key;				/* the column naming the run, or (spectrum_bins) the spectrum */
};

/*
 * The tables of a run, in the order a copy must fill them: runs (key: id),
 * every table with a run_id column in the order the schema made them (a
 * row's parent first), then spectrum_bins (key: spectrum_id, of spectra).
 * t [max]. Returns how many, or a negative errno.
 */
int store_tables(struct store *st, struct store_table *t, int max);

typedef int (*store_row_cb)(void *ctx, const struct store_value *v);
/*
 * Each row of t whose key column equals key (every row when all), in the
 * order they were written; v [t->ncols] is valid during the call. A
 * non-zero return of cb stops and is returned. Returns 0 or a negative errno.
 */
int store_foreach_row(struct store *st, const struct store_table *t, bool all, int64_t key,
		      store_row_cb cb, void *ctx);
/* Insert the row v [t->ncols] into t, between store_begin_copy and store_end_copy. 0 or <0. */
int store_put_row(struct store *st, const struct store_table *t, const struct store_value *v);
/* One transaction for store_put_row (RW): begun, then committed (commit) or rolled back. 0 or <0. */
int store_begin_copy(struct store *st);
int store_end_copy(struct store *st, bool commit);

#endif

/*
 * run.h - the pipeline: driver -> ring -> detector -> QC -> spectra ->
 * peaks -> store, for one run.
 *
 * run is the only module that knows the whole pipeline. An acquisition
 * thread reads the driver into a single-producer single-consumer ring (and,
 * for a replayed file, a third thread hashes the file); the calling thread
 * consumes the ring, detects hits, judges them and averages the accepted
 * ones; run_save then finds the peaks and writes the run in one
 * transaction. The store is opened only when there is a run to write, so
 * a bad recording never touches the database. It does not parse options or print results (impactd.c,
 * report.c).
 *
 * Invariant: every buffer, FFTW plan and prepared statement is made in
 * run_create; the per-frame and per-hit path allocates nothing (the hit
 * list grows by doubling, a few times per run at most). Replay never drops
 * a frame: the producer waits when the ring is full. A live source (a
 * device, or replay paced in real time) cannot wait: frames it cannot put
 * in the ring are dropped and counted as an overrun; an overrun and a lost
 * device are gaps in the stream, stored with the run, and a hit whose
 * record spans one is rejected as data_gap, never averaged. With
 * opts.record, the acquisition thread also writes the raw counts it put in
 * the ring to a recording (rec.h), finished before the run is stored and
 * removed when it is not.
 */
#ifndef IMPACTD_RUN_H
#define IMPACTD_RUN_H

#include <signal.h>
#include <stdbool.h>
#include <stdint.h>

struct cfg;
struct store;
struct run;

/* One judged hit, as a session shows it (run_opts.on_hit). */
struct run_hit_event {
	int index;			/* 1-based, in stream order */
	double time_s;			/* trigger time from the start of the stream [s] */
	const char *reason;		/* NULL: accepted; else "double_hit", "overload", ... */
	double ratio;			/* double-hit ratio, NaN when not computed */
	int accepted, rejected;		/* counts so far, this hit included */
	bool override;			/* an operator's override of hit `index` (run_override) */
	const char *overrode;		/* then: the automatic verdict it replaced, or NULL when
					 * it restored it */
};

struct run_opts {
	const char *wheel;		/* wheel id stored with the run ("" allowed) */
	const char *operator_, *notes;	/* a session's, stored with the run; may be NULL */
	bool realtime;			/* pace replay at the file's sample rate: a live source */
	const char *record;		/* write the raw counts here (rec.h), or NULL */
	bool overrides;			/* keep what run_override needs (a copy per hit) */
	size_t ring_frames;		/* ring capacity [frames]; 0: the default, 10 s of 2 ch */
	volatile sig_atomic_t *stop;	/* set (by a signal handler) to abandon the run; may be NULL */
	volatile sig_atomic_t *finish;	/* set to end the stream now and keep the run; may be NULL */
	bool stop_at_target;		/* end the stream at the hit that reaches an.averages */
	/* called on the processing thread after each verdict; may be NULL */
	void (*on_hit)(void *arg, const struct run_hit_event *ev);
	void *on_hit_arg;
};

struct run_result {
	int64_t run_id;			/* stored run */
	uint64_t frames;		/* frames processed */
	int hits, accepted, rejected;	/* rejected includes not_used */
	double hit_ms_mean, hit_ms_max;	/* [ms] from a complete record to its verdict and the
					 * updated averages, keeping the record included */
	const char *recording;		/* the finished recording stored with the run, or "" */
};

/* A session's stream as it goes, for status; any thread may ask. */
struct run_live {
	bool device_lost;		/* the device is lost now, the driver reconnecting */
	unsigned gaps;			/* discontinuities so far (a lost device, an overrun) */
	unsigned overruns;		/* times the ring was full and frames were dropped */
	uint64_t overrun_frames;	/* frames dropped */
};

/*
 * Build the pipeline for cfg (borrowed; must outlive the run) and open its
 * driver. Returns 0 or a negative errno (logged); *out untouched on error.
 */
int run_create(struct run **out, const struct cfg *cfg, const struct run_opts *opts);
/* NULL is a no-op. Stops threads still running. */
void run_destroy(struct run *r);

/*
 * Start the acquisition and process the stream to its end, or until
 * *opts->finish is set (a hit still being recorded is then truncated), or,
 * with opts->stop_at_target, until the hit that brings the accepted count
 * to an.averages (nothing after it is read). Every hit is judged, accepted
 * hits averaged. Returns 0, -EINTR when *opts->stop was set, or another
 * negative errno (logged: a bad sample, a truncated file).
 */
int run_execute(struct run *r);

/*
 * Find the peaks and write the run into st (an open RW store, borrowed) in
 * one transaction. Call once, after run_execute returned 0. Returns 0, or a
 * negative errno with nothing stored.
 */
int run_save(struct run *r, struct store *st);

/*
 * A pipeline that analyses again the stored records of run parent in st
 * (borrowed), with cfg (borrowed): parent_cfg is the parent's own, and
 * what the records were cut with (rate, range, block, pretrigger,
 * channels) must be the same in both. Returns 0 or a negative errno
 * (logged).
 */
int run_create_reprocess(struct run **out, const struct cfg *cfg, const struct cfg *parent_cfg,
			 struct store *st, int64_t parent);
/*
 * Judge and average the parent's hits again from their records (truncated
 * hits stay truncated). Then run_save stores a new run linked to the parent.
 * Returns 0 or a negative errno (logged).
 */
int run_execute_reprocess(struct run *r);

/*
 * The operator's verdict on the last hit of a running run_execute, from
 * another thread (opts.overrides): accept a rejected hit, or reject an
 * accepted one (its spectra are taken out exactly). Waits for the
 * processing thread, at most 5 s. Returns the hit's index, or a negative
 * errno with msg [size: len] saying why (no hit yet, already so, a
 * truncated or data_gap record, the session ending).
 */
int run_override(struct run *r, bool accept, char *msg, size_t len);
/* The live counters of a running run_execute (thread-safe). live: output. */
void run_get_live(struct run *r, struct run_live *live);
/* Counts and the id of the stored run. res: output. */
void run_get_result(const struct run *r, struct run_result *res);

#endif

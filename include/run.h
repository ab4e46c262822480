/*
 * run.h - the pipeline for one run: driver -> ring -> detector -> verdict
 * -> spectra -> peaks -> store.
 *
 * run is the only module that knows the whole pipeline; it orchestrates
 * its neighbours. run_acq reads the driver on its own thread into a ring
 * (and hashes a replayed file, and taps the counts into a recording); the
 * calling thread, the processing thread, takes the frames in stream
 * order, detects hits (detect.h), gives each its verdict and averages the
 * accepted ones (verdict.h), and keeps their records (run_save.h), which
 * run_store then writes in one transaction. The store is opened only when
 * there is a run to write, so a bad recording never touches the database.
 * It does not parse options or print results (impactd.c, report.c), and
 * does not reprocess stored runs (reprocess.h).
 *
 * Invariant: every buffer, FFTW plan and prepared statement is made in
 * run_create; the per-frame and per-hit path allocates nothing (the hit
 * list grows by doubling, a few times per run at most). A hit whose record
 * spans a gap in the stream is rejected as data_gap, never averaged.
 *
 * Threads: run_create, run_execute, run_store and run_destroy are called
 * from one thread, the processing thread. run_override and run_get_live
 * may be called from any other thread while run_execute runs; the flags
 * in run_opts may be set from any thread or a signal handler.
 */
#ifndef IMPACTD_RUN_H
#define IMPACTD_RUN_H

#include <pthread.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stdint.h>

#include "run_acq.h"
#include "verdict.h"

struct cfg;
struct store;
struct run;
struct view;
struct level_snapshot;

/* One judged hit, as a session shows it (run_opts.on_hit). */
struct run_hit_event {
	int index;			/* 1-based, in stream order */
	double time_s;			/* trigger time from the start of the stream [s] */
	enum verdict_kind verdict;	/* accepted, or why it was rejected */
	double ratio;			/* double-hit ratio, NaN when not computed */
	int accepted, rejected;		/* counts so far, this hit included */
	bool override;			/* an operator's override of hit `index` (run_override) */
	enum verdict_kind overrode;	/* then: the automatic verdict it replaced, or
					 * VERDICT_NONE when it restored it */
};

struct run_opts {
	const char *wheel;		/* wheel id stored with the run ("" allowed) */
	const char *operator_, *notes;	/* a session's, stored with the run; may be NULL */
	bool realtime;			/* pace replay at the file's sample rate: a live source */
	const char *record;		/* write the raw counts here (rec.h), or NULL */
	bool overrides;			/* keep what run_override needs (a copy per hit) */
	size_t ring_frames;		/* ring capacity [frames]; 0: the default, 10 s of 2 ch */
	atomic_int *stop;		/* set (any thread, a signal handler) to abandon the run;
					 * may be NULL */
	atomic_int *finish;		/* set (any thread) to end the stream now and keep the
					 * run; may be NULL */
	bool stop_at_target;		/* end the stream at the hit that reaches an.averages */
	/* called on the processing thread after each verdict; may be NULL */
	void (*on_hit)(void *arg, const struct run_hit_event *ev);
	void *on_hit_arg;
	/* held around the run's transaction only, when runs share a store; may be NULL */
	pthread_mutex_t *store_lock;
};

/* How far a running run_execute is (run_get_progress). */
struct run_progress {
	uint64_t frames;		/* processed */
	int64_t length;			/* frames of the source, -1 for a device */
	int hits;			/* judged */
};

struct run_result {
	int64_t run_id;			/* stored run */
	uint64_t frames;		/* frames processed */
	int hits, accepted, rejected;	/* rejected includes not_used */
	double hit_ms_mean, hit_ms_max;	/* [ms] from a complete record to its verdict and the
					 * updated averages, keeping the record included */
	const char *recording;		/* the finished recording stored with the run, or "" */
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
int run_store(struct run *r, struct store *st);

/*
 * The operator's verdict on hit index (1-based; 0: the last) of a running
 * run_execute, from another thread (opts.overrides): accept a rejected
 * hit, or reject an accepted one (its spectra are taken out exactly; for a
 * hit before the last, the averages are computed again from the kept
 * records, verdict_override_hit). Waits for the
 * processing thread, at most 5 s; an answer always belongs to its own
 * request (each carries a sequence number). Returns the hit's index, or a negative
 * errno with msg [size: len] saying why (no hit yet, already so, a
 * truncated or data_gap record, the session ending).
 */
int run_override(struct run *r, int index, bool accept, char *msg, size_t len);
/*
 * Hit index (1-based; 0: the last) of a running run_execute as a screen
 * shows it (view.h): its record, its spectrum and the running average's,
 * from another thread (opts.overrides), as run_override waits. Returns
 * the index, or a negative errno with msg saying why (no such hit, no
 * record: truncated or not kept).
 */
int run_view(struct run *r, int index, struct view *out, char *msg, size_t len);
/* The live counters of a running run_execute (any thread). live: output. */
void run_get_live(struct run *r, struct run_acq_live *live);
/*
 * The live level of every channel (level.h): the last second processed,
 * any thread. 0, or -ENOTSUP for a run without opts.overrides (a replay).
 */
int run_get_level(struct run *r, struct level_snapshot *out);
/* How far it is: any thread, while run_execute runs or after. p: output. */
void run_get_progress(struct run *r, struct run_progress *p);
/* Counts and the id of the stored run. res: output. */
void run_get_result(const struct run *r, struct run_result *res);

#endif

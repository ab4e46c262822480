/*
 * batch.h - replays of recordings, one stored run per file, several at a
 * time: `impactd --replay F1 F2 ... [--jobs N]`, a directory for its files.
 *
 * Each file is one run (run.h) on a worker thread of its own, N at a time,
 * taken in the order given; every run is computed in parallel and only its
 * transaction is serialised, under one lock on one store connection,
 * opened when the first run is ready to be written (so files that all
 * fail never create a database). A file that fails is named and the
 * others go on. Meanwhile the calling thread draws the progress
 * (progress.h). One file prints its summary as a single replay always
 * did; several print one row per file (report.h), in the order given.
 * It parses no options (impactd.c) and analyses nothing itself.
 *
 * Exit status, as for one file: 0 when every run is stored, 1 when one
 * failed, 128 + N after signal N (*stop: the runs are abandoned, nothing
 * half stored). Threads: the caller's thread, which must be the one that
 * takes the signals; the workers block them (thread.h).
 */
#ifndef IMPACTD_BATCH_H
#define IMPACTD_BATCH_H

#include <stdatomic.h>
#include <stdbool.h>
#include <stddef.h>

#include "report.h"

#define BATCH_MAX_JOBS 64

struct cfg;

struct batch_opts {
	char *const *files;		/* [nfiles], borrowed */
	size_t nfiles;
	int jobs;			/* runs at once, 1..BATCH_MAX_JOBS */
	const char *wheel;		/* stored with every run */
	bool realtime;			/* pace each replay at its sample rate */
	bool quiet;			/* no progress line */
	enum report_fmt fmt;		/* the summary or the rows: table or JSON */
	atomic_int *stop;		/* the signal that abandons the runs, or 0 */
};

/*
 * Replay every file with configuration c (its [acquisition] file is
 * replaced by each), into c's store. Returns the exit status.
 */
int batch_replay(const struct cfg *c, const struct batch_opts *o);

/*
 * paths [n] with every directory replaced by its recordings (the regular
 * files libsndfile has an extension for, not hidden, sorted by name), into
 * *files [*nfiles] (batch_free). 0, or -ENOENT / -ENOMEM (logged, naming
 * the path).
 */
int batch_expand(char *const *paths, size_t n, char ***files, size_t *nfiles);
/* Free batch_expand's list; NULL is a no-op. */
void batch_free(char **files, size_t nfiles);

#endif

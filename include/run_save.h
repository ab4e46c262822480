/*
 * run_save.h - a run's results as rows of the store, written in one
 * transaction.
 *
 * run_save keeps the raw record of every complete hit while the run goes
 * on (keep.h: compressed on a thread of its own, into a temporary file,
 * when [store] keep_records is on), and at the end
 * turns the verdicts and the averaged spectra into rows: the run and its
 * channels, hits and records, gaps, every spectrum of every channel, the
 * peaks and antiresonances (peaks.h) and the wheel model's predictions
 * (wheel.h). Everything that is computed is computed before the
 * transaction opens; inside it, only rows are written, the records as the
 * blobs they were kept as. It does not judge
 * hits (verdict.h) or read a stream (run.h, reprocess.h).
 *
 * Invariant: a run is in the store whole or not at all. Every buffer is
 * sized in run_save_create; keeping a record copies it and allocates
 * nothing. One thread calls it: the run's processing thread.
 */
#ifndef IMPACTD_RUN_SAVE_H
#define IMPACTD_RUN_SAVE_H

#include <pthread.h>
#include <stddef.h>
#include <stdint.h>

struct cfg;
struct recblob_conv;
struct run_acq_gap;
struct store;
struct verdict;
struct run_save;

/* What the run was, besides its verdicts and spectra; strings borrowed, "" = none. */
struct run_save_meta {
	const char *wheel, *operator_, *notes;
	const char *source;		/* the file replayed, or the device */
	const char *source_sha256;	/* hex of the source's bytes, "" when unknown */
	const char *started_at;		/* ISO 8601 UTC; "" = now */
	const char *recording;		/* the session's finished recording */
	int64_t parent_id;		/* reprocessing: the run analysed again; 0 = none */
	const char *stand;		/* the stand that measured it; NULL: [store] stand, or the host name */
	double sample_rate;		/* [Hz] */
	uint64_t frames;		/* frames in the stream */
	const struct run_acq_gap *gaps;	/* [ngaps], in stream order (run_acq.h) */
	size_t ngaps;
	pthread_mutex_t *lock;		/* held around the transaction only; NULL = none */
};

/*
 * Sized for cfg (borrowed; must outlive s): its channels, block, and
 * whether records are kept; conv [nch] (copied; NULL: none) is how the
 * source's counts became the values, so records are kept as counts.
 * Returns 0, or a negative errno (logged).
 */
int run_save_create(struct run_save **out, const struct cfg *cfg, const struct recblob_conv *conv);
/* NULL is a no-op. */
void run_save_destroy(struct run_save *s);

/*
 * Keep one hit's record [nch][block] (borrowed) until the run is written.
 * Returns its index (>= 0), -1 when records are not kept, or -EIO (logged).
 */
long run_save_keep(struct run_save *s, const float *rec);
/*
 * Record idx, as run_save_keep returned it, back into rec [nch * block]
 * (waits for the keeper). 0, -ENOENT (records not kept) or -EIO (logged).
 */
int run_save_get_record(struct run_save *s, long idx, float *rec);
/*
 * Hit record idx (run_save_keep's) was accepted: its floats rec [nch][block]
 * (borrowed, the very values kept) go into the modal fit's sums now, on the
 * per-hit path (a sum, no allocation), so the run's end reads no record
 * back. At the end the sums are used only when no override stands and
 * they hold as many records as hits are accepted; else they are summed
 * again from the records. The processing thread.
 */
void run_save_accepted(struct run_save *s, long idx, const float *rec);
/* Keep a record already encoded (recblob.h: a stored run's, reprocessed), blob [len] copied. */
long run_save_keep_blob(struct run_save *s, const void *blob, size_t len);

/*
 * Compute the results of v's hits and spectra, then write the run into st
 * (an open read-write store, borrowed) in one transaction. Returns 0 with
 * *run_id set, or a negative errno with nothing stored.
 */
int run_save_write(struct run_save *s, struct store *st, const struct verdict *v,
		   const struct run_save_meta *m, int64_t *run_id);

#endif

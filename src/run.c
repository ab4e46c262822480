/*
 * run.c - the pipeline for one run (see run.h).
 *
 * Order of work:
 *   run_execute 1. start the acquisition thread (driver -> ring) and the hash thread
 *               2. consume the ring: detector -> QC verdict -> spectra of accepted hits
 *   run_save    3. spectra -> peaks, in one transaction with the run, channels, hits
 */
#include "run.h"
#include "cfg.h"
#include "detect.h"
#include "drv.h"
#include "hash.h"
#include "log.h"
#include "peaks.h"
#include "qc.h"
#include "rec.h"
#include "ring.h"
#include "spec.h"
#include "store.h"
#include "wheel.h"

#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <sched.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define RUN_RING_BYTES (4u << 20)	/* 4 MiB: 10 s of 2 channels at 51.2 kS/s */
#define RUN_CHUNK 4096			/* frames per driver read */
#define RUN_BATCH 65536			/* frames per ring read at most */
#define RUN_IDLE_US 500			/* consumer's nap on an empty ring: lets a batch gather */
#define RUN_MAX_PEAKS 512		/* per channel */
#define RUN_CFG_TEXT 16384		/* bytes of configuration snapshot */
#define RUN_MAX_PREDICTIONS 1024	/* wheel model modes stored per run (modes <= 200: 3 per n) */
#define RUN_GAPQ 256			/* gaps published and not yet collected, at most */

/* Discontinuities of the stream, as the gaps table names them. */
enum { RUN_GAP_DEVICE_LOST = 1, RUN_GAP_OVERRUN };
static const char *const gap_kind_name[] = { NULL, "device_lost", "overrun" };

struct gap {
	uint64_t pos;			/* frames before it: frames pos - 1 and pos are not adjacent */
	int kind;
};

struct hit_rec {
	int64_t frame;
	double time_s;
	const char *reason;		/* NULL = accepted */
	double ratio;			/* double-hit QC ratio, NaN if not computed */
	double peak[CFG_MAX_CHANNELS];	/* max |x| per channel */
	bool has_peak;
	int64_t start;			/* first frame of its record */
	long rec;			/* its record's index in the record file, or -1 */
	const char *overrode;		/* the automatic verdict an operator overrode, or NULL */
};

/* on_hit's `fixed` that accepts without judging (reprocessing an operator's accept) */
static const char accept_fixed[] = "";

struct run {
	const struct cfg *cfg;
	struct store *st;
	struct run_opts opts;
	struct drv *drv;
	struct ring *ring;
	struct detect *det;
	struct spec *spec;
	size_t nch, block, pre, nb;
	double rate;

	double *qc_work;		/* [qc_lpc_work_size(block)] */
	double full_scale[CFG_MAX_CHANNELS];	/* physical units */

	struct hit_rec *hits;
	size_t nhits, cap_hits;
	int accepted, rejected;
	double hit_ms_sum, hit_ms_max;	/* verdict + averages, per judged hit */
	int timed;

	/*
	 * A live source never waits for a full ring: what it cannot put there
	 * is dropped and counted, as a gap. The acquisition thread publishes
	 * gaps in gapq before the first frame after them; the processing thread
	 * collects them into gaps, then judges the hits against them.
	 */
	bool live;
	float *scratch;			/* [RUN_CHUNK * nch] frames read while the ring is full */
	struct gap gapq[RUN_GAPQ];
	atomic_uint gaps_pub, gaps_got;	/* published, collected */
	atomic_uint gaps_begun;		/* gaps so far, the one going on included */
	int gap_pending;		/* acquisition side: kind of a gap not published yet */
	uint64_t acq_frames;		/* acquisition side: frames committed */
	atomic_bool lost;		/* the device is lost now */
	atomic_uint overruns;		/* ring overruns */
	atomic_uint_fast64_t overrun_frames;
	struct gap *gaps;		/* collected, in stream order */
	size_t ngaps, cap_gaps;
	/*
	 * An operator's override of the last verdict (run_override) is asked on
	 * another thread and served by the processing thread between batches:
	 * the sums before the last accepted record (spec_mark) and a copy of the
	 * last record make it exact both ways.
	 */
	float *lastrec;			/* [nch * block], with opts.overrides: the last
					 * complete record (a truncated hit has none) */
	pthread_mutex_t ov_mu;
	pthread_cond_t ov_cv;
	atomic_int ov_req;		/* 0 none, 1 accept, -1 reject */
	bool executing, ov_done;	/* under ov_mu */
	int ov_rc;
	char ov_msg[160];

	struct rec *rec;		/* the session's raw recording, or NULL */
	struct ring *cring;		/* with rec: the frames' raw counts (int32 in float slots) */
	bool rec_failed;

	pthread_t acq_thread, hash_thread;
	bool acq_started, hash_started;
	atomic_int acq_done;		/* 0 running, 1 finished */
	atomic_int acq_status;		/* 0 end of data, <0 error */
	atomic_int acq_quit;		/* ask the acquisition thread to stop */
	int hash_rc;
	char sha256[65];

	/* results, sized once */
	double *mag, *phase, *coh, *floor_;
	double complex *frf;
	struct peaks_item *items;
	char *cfgtext;			/* [RUN_CFG_TEXT] configuration snapshot */

	FILE *records;			/* raw records of the hits, until the run is stored */
	long nrec;			/* records written */
	float *recbuf;			/* [nch * block] one record, to and from storage */
	struct store_run parent;	/* reprocess: the run the records come from */
	bool reprocess;
	int64_t run_id;
	uint64_t frames;
	char recorded[CFG_PATH_MAX];	/* the recording stored with the run, "" = none */
};

/* ---- threads ----------------------------------------------------------- */

static void nap(long usec)
{
	struct timespec t = { 0, usec * 1000 };

	nanosleep(&t, NULL);
}

/* Acquisition side: publish the pending gap, unless the queue is full. */
static bool publish_gap(struct run *r)
{
	unsigned pub = atomic_load_explicit(&r->gaps_pub, memory_order_relaxed);

	if (pub - atomic_load_explicit(&r->gaps_got, memory_order_acquire) >= RUN_GAPQ)
		return false;
	r->gapq[pub % RUN_GAPQ] = (struct gap){ .pos = r->acq_frames, .kind = r->gap_pending };
	atomic_store_explicit(&r->gaps_pub, pub + 1, memory_order_release);
	r->gap_pending = 0;
	return true;
}

/* Frames that do not reach the ring: counted, and a gap before the next ones. */
static void drop(struct run *r, size_t n, int kind)
{
	if (r->gap_pending == 0) {
		r->gap_pending = kind;
		atomic_fetch_add(&r->gaps_begun, 1);
		if (kind == RUN_GAP_OVERRUN)
			atomic_fetch_add(&r->overruns, 1);
	}
	atomic_fetch_add(&r->overrun_frames, n);
}

/*
 * Processing side: record the counts of the n frames the pipeline took, from
 * the counts ring; a failed recording ends there, the run goes on.
 */
static void record(struct run *r, const float *counts, size_t n)
{
	for (size_t off = 0; off < n && !r->rec_failed; off += REC_MAX_FRAMES) {
		size_t m = n - off < REC_MAX_FRAMES ? n - off : REC_MAX_FRAMES;

		if (rec_write(r->rec, (const int32_t *)(const void *)(counts + off * r->nch), m) < 0) {
			log_err("the session's recording stopped: the run goes on without it");
			r->rec_failed = true;
		}
	}
}

static void *acq_main(void *arg)
{
	struct run *r = arg;
	int status = 0;

	/* the driver writes straight into the ring: no copy on the way */
	while (!atomic_load(&r->acq_quit)) {
		float *room, *croom = NULL;
		size_t n = ring_reserve(r->ring, &room, RUN_CHUNK);
		bool full;
		ssize_t got;

		if (r->cring)	/* the counts ring moves in lockstep: the same room */
			n = ring_reserve(r->cring, &croom, n);
		full = n == 0;

		if (full && !r->live) {		/* a file waits for the consumer */
			nap(50);
			continue;
		}
		got = full ? drv_read(r->drv, r->scratch, RUN_CHUNK) : drv_read(r->drv, room, n);
		if (got == -ENOTCONN) {		/* the driver reconnects; we keep asking */
			if (!atomic_load(&r->lost) && r->gap_pending == 0) {
				r->gap_pending = RUN_GAP_DEVICE_LOST;
				atomic_fetch_add(&r->gaps_begun, 1);
			}
			atomic_store(&r->lost, true);
			continue;
		}
		if (got == -ENODATA)
			break;
		if (got < 0) {
			if (!atomic_load(&r->acq_quit))	/* else: stop cancelled the read */
				status = (int)got;
			break;
		}
		if (got == 0)
			continue;
		atomic_store(&r->lost, false);
		if (full || (r->gap_pending && !publish_gap(r))) {
			drop(r, (size_t)got, RUN_GAP_OVERRUN);
			continue;
		}
		if (r->cring) {	/* committed first: the consumer sees its counts with the frames */
			memcpy(croom, drv_get_raw(r->drv), sizeof(int32_t) * r->nch * (size_t)got);
			ring_commit(r->cring, (size_t)got);
		}
		ring_commit(r->ring, (size_t)got);
		r->acq_frames += (uint64_t)got;
	}
	atomic_store(&r->acq_status, status);
	atomic_store(&r->acq_done, 1);
	return NULL;
}

/* Processing side: take the gaps published so far (before the frames after them). */
static int collect_gaps(struct run *r)
{
	unsigned pub = atomic_load_explicit(&r->gaps_pub, memory_order_acquire);
	unsigned got = atomic_load_explicit(&r->gaps_got, memory_order_relaxed);

	for (; got != pub; got++) {
		if (r->ngaps == r->cap_gaps) {		/* rare: a gap is an event */
			size_t cap = r->cap_gaps ? 2 * r->cap_gaps : 64;
			struct gap *g = realloc(r->gaps, cap * sizeof(*g));

			if (g == NULL)
				return -ENOMEM;
			r->gaps = g;
			r->cap_gaps = cap;
		}
		r->gaps[r->ngaps++] = r->gapq[got % RUN_GAPQ];
		log_warn("stream gap before frame %llu (%s)",
			 (unsigned long long)r->gaps[r->ngaps - 1].pos,
			 gap_kind_name[r->gaps[r->ngaps - 1].kind]);
		atomic_store_explicit(&r->gaps_got, got + 1, memory_order_release);
	}
	return 0;
}

/* Does a record of block frames from start hold a gap? */
static bool spans_gap(const struct run *r, int64_t start, size_t block)
{
	for (size_t i = r->ngaps; i-- > 0;) {
		int64_t pos = (int64_t)r->gaps[i].pos;

		if (pos <= start)
			return false;
		if (pos < start + (int64_t)block)
			return true;
	}
	return false;
}

static void *hash_main(void *arg)
{
	struct run *r = arg;
	struct sched_param sp = { 0 };

	/* provenance only: run when a core is idle, never ahead of acquisition */
	pthread_setschedparam(pthread_self(), SCHED_IDLE, &sp);

	r->hash_rc = hash_file_sha256(r->cfg->acq.file, r->sha256);
	return NULL;
}

/* ---- lifecycle --------------------------------------------------------- */

/* The part of the pipeline after the detector: QC, spectra, results, records. */
static int run_build_analysis(struct run *r)
{
	const struct cfg *c = r->cfg;
	struct spec_params sp;
	int rc;

	sp = (struct spec_params){
		.nfft = r->block, .rate = r->rate, .nch = r->nch, .force_ch = c->force_ch,
		.pre = r->pre, .window = c->an.window == CFG_WIN_EXP ? SPEC_WIN_EXP : SPEC_WIN_RECT,
		.exp_end = c->an.exp_end, .force_window = c->force_ch >= 0 ? c->an.force_window : 0,
	};
	if ((rc = spec_create(&r->spec, &sp)) < 0)
		goto fail;
	r->nb = spec_get_bins(r->spec);
	rc = -ENOMEM;
	r->qc_work = malloc(sizeof(double) * qc_lpc_work_size(r->block));
	r->mag = malloc(sizeof(double) * r->nb);
	r->phase = malloc(sizeof(double) * r->nb);
	r->coh = malloc(sizeof(double) * r->nb);
	r->floor_ = malloc(sizeof(double) * r->nb);
	r->frf = malloc(sizeof(double complex) * r->nb);
	r->items = malloc(sizeof(*r->items) * RUN_MAX_PEAKS);
	r->cfgtext = malloc(RUN_CFG_TEXT);
	r->cap_hits = 1024;
	r->hits = malloc(sizeof(*r->hits) * r->cap_hits);
	if (!r->qc_work || !r->mag || !r->phase || !r->coh ||
	    !r->floor_ || !r->frf || !r->items || !r->hits || !r->cfgtext)
		goto fail;
	for (size_t i = 0; i < r->nch; i++)	/* PCM full scale, or range_v of a float file */
		r->full_scale[i] = c->acq.range_v * cfg_channel_units_per_volt(&c->ch[i]);
	r->recbuf = malloc(sizeof(float) * r->nch * r->block);
	if (r->recbuf == NULL)
		goto fail;
	/* fault the per-hit buffers in now, not at the first hit */
	memset(r->qc_work, 0, sizeof(double) * qc_lpc_work_size(r->block));
	memset(r->recbuf, 0, sizeof(float) * r->nch * r->block);
	if (c->store.keep_records && (r->records = tmpfile()) == NULL) {
		rc = -errno;
		log_err("cannot create a temporary file for the hit records: %s", strerror(errno));
		goto fail;
	}
	return 0;
fail:
	return rc;
}

/* A run with its sizes set from c and nothing built yet; NULL without memory. */
static struct run *run_alloc(const struct cfg *c)
{
	struct run *r = calloc(1, sizeof(*r));

	if (r == NULL)
		return NULL;
	r->cfg = c;
	r->nch = c->nch;
	r->block = c->an.block;
	r->pre = (size_t)llround(c->trig.pretrigger * c->acq.sample_rate);
	r->rate = c->acq.sample_rate;
	atomic_init(&r->acq_done, 0);
	atomic_init(&r->acq_status, 0);
	atomic_init(&r->acq_quit, 0);
	atomic_init(&r->ov_req, 0);
	pthread_mutex_init(&r->ov_mu, NULL);
	pthread_cond_init(&r->ov_cv, NULL);
	return r;
}

int run_create(struct run **out, const struct cfg *c, const struct run_opts *o)
{
	struct run *r;
	struct detect_params dp;
	int rc;

	if ((r = run_alloc(c)) == NULL)
		return -ENOMEM;
	r->opts = *o;
	if ((rc = drv_open(&r->drv, c, o->realtime)) < 0)
		goto fail;
	r->rate = drv_get_rate(r->drv);
	rc = -ENOMEM;
	if (ring_create(&r->ring, r->nch, o->ring_frames ? o->ring_frames
						       : RUN_RING_BYTES / (sizeof(float) * r->nch)) < 0)
		goto fail;
	dp = (struct detect_params){
		.nch = r->nch, .trig_ch = (size_t)c->trig.ch, .level = c->trig.level,
		.block = r->block, .pre = r->pre,
		.holdoff = (size_t)llround(c->trig.holdoff * r->rate), .rate = r->rate,
	};
	if ((rc = detect_create(&r->det, &dp)) < 0)
		goto fail;
	if ((rc = run_build_analysis(r)) < 0)
		goto fail;
	r->live = o->realtime || strcmp(c->acq.driver, "replay") != 0;
	if ((r->scratch = malloc(sizeof(float) * RUN_CHUNK * r->nch)) == NULL) {
		rc = -ENOMEM;
		goto fail;
	}
	if (o->overrides) {	/* faulted in now, not at the first hit */
		if ((r->lastrec = malloc(sizeof(float) * r->nch * r->block)) == NULL) {
			rc = -ENOMEM;
			goto fail;
		}
		memset(r->lastrec, 0, sizeof(float) * r->nch * r->block);
	}
	if (o->record && ((rc = ring_create(&r->cring, r->nch, ring_get_capacity(r->ring))) < 0 ||
			  (rc = rec_open(&r->rec, o->record, c, r->drv, o->wheel)) < 0))
		goto fail;
	*out = r;
	return 0;
fail:
	run_destroy(r);
	return rc;
}

static void run_join(struct run *r)
{
	if (r->acq_started) {
		atomic_store(&r->acq_quit, 1);
		drv_stop(r->drv);	/* a blocked read returns now */
		pthread_join(r->acq_thread, NULL);
		r->acq_started = false;
	}
	if (r->hash_started) {
		pthread_join(r->hash_thread, NULL);
		r->hash_started = false;
	}
}

void run_destroy(struct run *r)
{
	if (r == NULL)
		return;
	run_join(r);
	if (r->rec) {
		log_info("%s: recording discarded with its session", rec_get_path(r->rec));
		rec_close(r->rec, false);
	}
	drv_close(r->drv);
	ring_destroy(r->ring);
	ring_destroy(r->cring);
	detect_destroy(r->det);
	spec_destroy(r->spec);
	free(r->qc_work);
	free(r->mag);
	free(r->phase);
	free(r->coh);
	free(r->floor_);
	free(r->frf);
	free(r->items);
	free(r->cfgtext);
	free(r->recbuf);
	if (r->records)
		fclose(r->records);
	free(r->hits);
	free(r->gaps);
	free(r->scratch);
	free(r->lastrec);
	pthread_mutex_destroy(&r->ov_mu);
	pthread_cond_destroy(&r->ov_cv);
	free(r);
}

/* ---- per hit ------------------------------------------------------------ */

/* Verdict of one complete record: NULL (accepted) or a reason. */
static const char *judge(struct run *r, const float *rec, struct hit_rec *h)
{
	const struct cfg *c = r->cfg;
	bool overload = false;
	double z;

	for (size_t ch = 0; ch < r->nch; ch++) {
		float m;

		if (qc_overload(rec + ch * r->block, r->block, r->full_scale[ch], &m))
			overload = true;
		h->peak[ch] = m;
	}
	h->has_peak = true;
	if (overload)
		return "overload";
	if (c->force_ch >= 0) {
		h->ratio = qc_double_force(rec + (size_t)c->force_ch * r->block, r->block, r->pre, r->rate);
		return h->ratio > QC_FORCE_RATIO ? "double_hit" : NULL;
	}
	/* no force: the trigger channel, which the impact excites most directly */
	h->ratio = qc_double_lpc(rec + (size_t)c->trig.ch * r->block, r->block, r->pre, r->rate,
				 r->qc_work, &z);
	log_debug("double-hit check: ratio %.3f, %.1f RMS", h->ratio, z);
	return h->ratio > QC_LPC_RATIO && z > QC_LPC_MIN_Z ? "double_hit" : NULL;
}

static double mono_ms(void)
{
	struct timespec t;

	clock_gettime(CLOCK_MONOTONIC, &t);
	return 1e3 * (double)t.tv_sec + 1e-6 * (double)t.tv_nsec;
}

/* fixed: a verdict known before judging ("data_gap"), or NULL. */
static int on_hit(struct run *r, const struct detect_hit *dh, const char *fixed)
{
	struct hit_rec *h;
	int target = r->cfg->an.averages;
	double t0 = mono_ms();	/* the record is complete: the verdict's latency starts */

	if (r->nhits == r->cap_hits) {		/* rare: doubles a few times per run */
		struct hit_rec *n = realloc(r->hits, sizeof(*n) * r->cap_hits * 2);

		if (n == NULL)
			return -ENOMEM;
		r->hits = n;
		r->cap_hits *= 2;
	}
	h = &r->hits[r->nhits++];
	memset(h, 0, sizeof(*h));
	h->frame = (int64_t)dh->trigger_frame;
	h->time_s = dh->time_s;
	h->ratio = NAN;
	h->start = dh->start_frame;
	h->rec = -1;
	if (r->records && !dh->truncated) {	/* kept as analysed, for reprocessing */
		if (fwrite(dh->data, sizeof(float), r->nch * r->block, r->records) !=
		    r->nch * r->block) {
			log_err("cannot keep a hit record: %s", strerror(errno));
			return -EIO;
		}
		h->rec = r->nrec++;
	}
	if (dh->truncated)
		h->reason = "truncated";
	else if (fixed == accept_fixed)
		h->reason = NULL;
	else if (fixed)
		h->reason = fixed;	/* across a gap, or an operator's reject */
	else
		h->reason = judge(r, dh->data, h);
	if (h->reason == NULL && target > 0 && r->accepted >= target)
		h->reason = "not_used";		/* the run had reached its target */
	if (h->reason == NULL) {
		if (r->lastrec)
			spec_mark(r->spec);	/* reject-last restores this */
		spec_add(r->spec, dh->data);
		r->accepted++;
	} else {
		r->rejected++;
	}
	if (r->lastrec && !dh->truncated)	/* accept-last adds this */
		memcpy(r->lastrec, dh->data, sizeof(float) * r->nch * r->block);
	{
		double ms = mono_ms() - t0;

		if (!dh->truncated) {
			r->hit_ms_sum += ms;
			r->hit_ms_max = ms > r->hit_ms_max ? ms : r->hit_ms_max;
			r->timed++;
		}
		log_debug("hit %zu at %.4f s: %s (%.2f ms)", r->nhits, h->time_s,
			  h->reason ? h->reason : "accepted", ms);
	}
	if (r->opts.on_hit) {
		struct run_hit_event ev = {
			.index = (int)r->nhits, .time_s = h->time_s, .reason = h->reason,
			.ratio = h->ratio, .accepted = r->accepted, .rejected = r->rejected,
		};

		r->opts.on_hit(r->opts.on_hit_arg, &ev);
	}
	return 0;
}

/*
 * The operator's verdict on the last hit: accept (a rejected hit whose
 * record is one hit's data) or reject (an accepted one). Overriding an
 * override restores the automatic verdict. Returns the hit's index, or a
 * negative errno with msg [size: len] saying why not.
 */
static int apply_override(struct run *r, bool accept, char *msg, size_t len)
{
	struct hit_rec *h;
	int idx = (int)r->nhits;

	if (r->nhits == 0) {
		snprintf(msg, len, "no hit yet in this session");
		return -ENOENT;
	}
	h = &r->hits[r->nhits - 1];
	if (accept == (h->reason == NULL)) {
		snprintf(msg, len, "hit %d is already %s%s%s%s", idx, accept ? "accepted" : "rejected",
			 h->reason ? " (" : "", h->reason ? h->reason : "", h->reason ? ")" : "");
		return -EALREADY;
	}
	if (accept) {
		if (strcmp(h->reason, "truncated") == 0 ||
		    strcmp(h->reason, "data_gap") == 0) {
			snprintf(msg, len, "hit %d is %s: its record is not one hit's data", idx, h->reason);
			return -EINVAL;
		}
		if (strcmp(h->reason, "not_used") == 0) {
			snprintf(msg, len, "hit %d came after the target was reached", idx);
			return -EINVAL;
		}
		spec_mark(r->spec);
		spec_add(r->spec, r->lastrec);
		h->overrode = h->overrode ? NULL : h->reason;	/* an override undone */
		h->reason = NULL;
		r->accepted++;
		r->rejected--;
	} else {
		if (spec_undo(r->spec) < 0) {	/* cannot happen: the last accept marked */
			snprintf(msg, len, "hit %d: its spectra cannot be taken back", idx);
			return -EIO;
		}
		h->reason = h->overrode ? h->overrode : "operator";
		h->overrode = h->overrode ? NULL : "accepted";
		r->accepted--;
		r->rejected++;
	}
	log_info("hit %d %s by the operator", idx, accept ? "accepted" : "rejected");
	if (r->opts.on_hit) {
		struct run_hit_event ev = {
			.index = idx, .time_s = h->time_s, .reason = h->reason, .ratio = h->ratio,
			.accepted = r->accepted, .rejected = r->rejected, .override = true,
			.overrode = h->overrode,
		};

		r->opts.on_hit(r->opts.on_hit_arg, &ev);
	}
	snprintf(msg, len, "hit %d %s", idx, accept ? "accepted" : "rejected");
	return idx;
}

/* Processing thread: serve a pending override request. */
static void serve_override(struct run *r)
{
	int req = atomic_exchange(&r->ov_req, 0);
	char msg[sizeof(r->ov_msg)];
	int rc;

	if (req == 0)
		return;
	rc = apply_override(r, req > 0, msg, sizeof(msg));
	pthread_mutex_lock(&r->ov_mu);
	r->ov_rc = rc;
	memcpy(r->ov_msg, msg, sizeof(msg));
	r->ov_done = true;
	pthread_cond_broadcast(&r->ov_cv);
	pthread_mutex_unlock(&r->ov_mu);
}

/* The processing loop starts (on) or ends (off): a request left is answered. */
static void overrides_open(struct run *r, bool on)
{
	pthread_mutex_lock(&r->ov_mu);
	r->executing = on;
	if (!on && atomic_exchange(&r->ov_req, 0) != 0) {
		r->ov_rc = -ECANCELED;
		snprintf(r->ov_msg, sizeof(r->ov_msg), "the session is ending");
		r->ov_done = true;
		pthread_cond_broadcast(&r->ov_cv);
	}
	pthread_mutex_unlock(&r->ov_mu);
}

int run_override(struct run *r, bool accept, char *msg, size_t len)
{
	struct timespec until;
	int rc = 0;

	if (r->lastrec == NULL) {
		snprintf(msg, len, "this run takes no override");
		return -ENOTSUP;
	}
	clock_gettime(CLOCK_REALTIME, &until);
	until.tv_sec += 5;
	pthread_mutex_lock(&r->ov_mu);
	if (!r->executing) {
		pthread_mutex_unlock(&r->ov_mu);
		snprintf(msg, len, "the session is ending");
		return -ECANCELED;
	}
	r->ov_done = false;
	atomic_store(&r->ov_req, accept ? 1 : -1);
	while (!r->ov_done && rc == 0)
		rc = pthread_cond_timedwait(&r->ov_cv, &r->ov_mu, &until);
	if (r->ov_done) {
		rc = r->ov_rc;
		snprintf(msg, len, "%s", r->ov_msg);
	} else {
		atomic_store(&r->ov_req, 0);
		rc = -ETIMEDOUT;
		snprintf(msg, len, "the session did not answer");
	}
	pthread_mutex_unlock(&r->ov_mu);
	return rc;
}

/* Has the run what it came for (stop_at_target)? */
static bool at_target(const struct run *r)
{
	return r->opts.stop_at_target && r->cfg->an.averages > 0 &&
	       r->accepted >= r->cfg->an.averages;
}

/*
 * Feed frames to the detector, handling every hit they complete; *fed:
 * frames taken. Returns 0, 1 when the run reached its target or was told
 * to finish (the frames after that hit are not taken), or a negative errno.
 */
static int feed(struct run *r, const float *frames, size_t n, size_t *fed)
{
	size_t off = 0, used;
	struct detect_hit dh;
	int rc = 0;

	while (off < n && rc == 0) {
		int got = detect_push(r->det, frames + off * r->nch, n - off, &used);

		off += used;
		if (got == 1) {
			detect_get_hit(r->det, &dh);
			if ((rc = on_hit(r, &dh, spans_gap(r, dh.start_frame, r->block) ? "data_gap"
										: NULL)) == 0 &&
			    (at_target(r) || (r->opts.finish && *r->opts.finish)))
				rc = 1;
		}
	}
	*fed = off;
	return rc;
}

/* ---- end of stream: spectra, peaks, store ------------------------------- */

/*
 * Store the FRF in r->frf as a quantity: magnitude and phase, or, with
 * receptance set, H/(-omega^2) (undefined at 0 Hz). Leaves |H| in r->mag.
 */
static int put_frf(struct run *r, const char *name, const char *quantity, const char *unit,
		   int receptance)
{
	double df = spec_get_df(r->spec);

	for (size_t k = 0; k < r->nb; k++) {
		double w = 2.0 * M_PI * df * (double)k;
		double complex h = receptance ? (k ? r->frf[k] / (-w * w) : NAN) : r->frf[k];

		r->mag[k] = cabs(h);
		r->phase[k] = carg(h) * 180.0 / M_PI;
	}
	return store_add_spectrum(r->st, r->run_id, name, quantity, unit, r->nb, df, r->mag,
				  r->phase, r->coh);
}

static int store_channel_results(struct run *r, size_t ch)
{
	const struct cfg *c = r->cfg;
	const char *name = c->ch[ch].name;
	double df = spec_get_df(r->spec);
	bool frf = c->force_ch >= 0;
	struct peaks_params pp = {
		.df = df, .fmin = c->an.fmin, .fmax = c->an.fmax,
		.prominence_db = c->an.peak_prominence_db, .decay_rate = spec_get_decay_rate(r->spec),
	};
	int rc, n;

	if ((int)ch == c->force_ch) {
		spec_get_amplitude(r->spec, ch, r->mag);
		return store_add_spectrum(r->st, r->run_id, name, "force_spectrum", "N/Hz", r->nb, df,
					  r->mag, NULL, NULL);
	}
	spec_get_amplitude(r->spec, ch, r->mag);
	if ((rc = store_add_spectrum(r->st, r->run_id, name, "acceleration_spectrum", "(m/s^2)/Hz",
				     r->nb, df, r->mag, NULL, NULL)) < 0)
		return rc;
	if (frf) {
		spec_get_coherence(r->spec, ch, r->coh);
		spec_get_h2(r->spec, ch, r->frf);
		if ((rc = put_frf(r, name, "accelerance_h2", "(m/s^2)/N", 0)) < 0)
			return rc;
		spec_get_h1(r->spec, ch, r->frf);
		if ((rc = put_frf(r, name, "receptance_h1", "m/N", 1)) < 0 ||
		    (rc = put_frf(r, name, "accelerance_h1", "(m/s^2)/N", 0)) < 0)
			return rc;
	}
	/* r->mag now holds the spectrum searched: |H1| with a force channel, else A */
	spec_get_noise_floor(r->spec, ch, frf, r->floor_);
	n = peaks_find(r->mag, r->floor_, r->nb, &pp, r->items, RUN_MAX_PEAKS);
	if (n < 0)
		return n;
	for (int i = 0; i < n; i++) {
		const struct peaks_item *it = &r->items[i];
		struct store_peak p = {
			.channel = name, .antiresonance = it->kind == PEAKS_ANTI,
			.frequency_hz = it->frequency, .level_db = it->level_db,
			.damping_ratio = it->damping, .coherence = frf ? r->coh[it->bin] : NAN,
			.prominence_db = it->prominence_db,
		};

		if ((rc = store_add_peak(r->st, r->run_id, &p)) < 0)
			return rc;
	}
	return 0;
}

static int store_run(struct run *r)
{
	const struct cfg *c = r->cfg;
	struct store_run sr;
	int rc;

	memset(&sr, 0, sizeof(sr));
	snprintf(sr.wheel, sizeof(sr.wheel), "%s", r->opts.wheel ? r->opts.wheel : "");
	snprintf(sr.operator_, sizeof(sr.operator_), "%s", r->opts.operator_ ? r->opts.operator_ : "");
	snprintf(sr.notes, sizeof(sr.notes), "%s", r->opts.notes ? r->opts.notes : "");
	if (r->rec) {		/* finished before the run that names it is stored */
		char path[sizeof(sr.recording)];

		snprintf(path, sizeof(path), "%s", rec_get_path(r->rec));
		if (rec_close(r->rec, !r->rec_failed) == 0 && !r->rec_failed) {
			snprintf(sr.recording, sizeof(sr.recording), "%s", path);
			snprintf(r->recorded, sizeof(r->recorded), "%s", path);
		}
		else
			log_warn("%s: the session's recording is incomplete: removed", path);
		r->rec = NULL;
	}
	if (r->reprocess) {		/* the same measurement, analysed again */
		snprintf(sr.source, sizeof(sr.source), "%s", r->parent.source);
		snprintf(sr.source_sha256, sizeof(sr.source_sha256), "%s", r->parent.source_sha256);
		snprintf(sr.started_at, sizeof(sr.started_at), "%s", r->parent.started_at);
		sr.parent_id = r->parent.id;
	} else {
		snprintf(sr.source, sizeof(sr.source), "%s", drv_get_source(r->drv));
		if (r->hash_rc == 0)
			snprintf(sr.source_sha256, sizeof(sr.source_sha256), "%s", r->sha256);
	}
	sr.sample_rate = r->rate;
	sr.block = (int64_t)r->block;
	sr.frames = (int64_t)r->frames;
	snprintf(sr.window, sizeof(sr.window), "%s", cfg_window_name(c->an.window));
	sr.exp_decay = spec_get_decay_rate(r->spec);
	sr.force_window = c->force_ch >= 0 ? c->an.force_window : 0;
	sr.averages_target = c->an.averages;
	if (cfg_format(c, r->cfgtext, RUN_CFG_TEXT) < 0)
		return -ENOSPC;
	sr.config = r->cfgtext;
	snprintf(sr.program_version, sizeof(sr.program_version), "impactd %s (%s)", IMPACTD_VERSION,
		 IMPACTD_REV);

	if ((rc = store_begin_run(r->st, &sr)) < 0)
		return rc;
	r->run_id = sr.id;
	for (size_t i = 0; i < r->nch; i++) {
		struct store_channel sc = {
			.position = (int)i, .file_index = c->ch[i].index,
			.force = c->ch[i].kind == CFG_CHAN_FORCE, .sensitivity = c->ch[i].sensitivity,
			.noise_floor = NAN,
		};

		snprintf(sc.name, sizeof(sc.name), "%s", c->ch[i].name);
		if (spec_get_count(r->spec) > 0 && spec_get_noise_floor(r->spec, i, 0, r->floor_) == 0)
			sc.noise_floor = r->floor_[0];
		if ((rc = store_add_channel(r->st, r->run_id, &sc)) < 0)
			goto fail;
	}
	for (size_t i = 0; i < r->nhits; i++) {
		const struct hit_rec *h = &r->hits[i];
		struct store_hit sh = {
			.index = (int)i + 1, .sample_index = h->frame, .time_s = h->time_s,
			.accepted = h->reason == NULL, .reason = h->reason,
			.double_hit_ratio = h->ratio, .nch = r->nch,
			.peak = h->has_peak ? h->peak : NULL, .overrode = h->overrode,
		};

		if ((rc = store_add_hit(r->st, r->run_id, &sh)) < 0)
			goto fail;
		if (h->rec >= 0) {
			size_t n = r->nch * r->block;

			if (fseek(r->records, h->rec * (long)(n * sizeof(float)), SEEK_SET) != 0 ||
			    fread(r->recbuf, sizeof(float), n, r->records) != n) {
				log_err("cannot read a hit record back: %s", strerror(errno));
				rc = -EIO;
				goto fail;
			}
			for (size_t ch = 0; ch < r->nch; ch++)
				if ((rc = store_add_record(r->st, r->run_id, sh.index, (int)ch, h->start,
							   r->recbuf + ch * r->block, r->block)) < 0)
					goto fail;
		}
	}
	for (size_t i = 0; i < r->ngaps; i++)
		if ((rc = store_add_gap(r->st, r->run_id, (int)i + 1, (int64_t)r->gaps[i].pos,
					gap_kind_name[r->gaps[i].kind])) < 0)
			goto fail;
	if (spec_get_count(r->spec) > 0)
		for (size_t i = 0; i < r->nch; i++)
			if ((rc = store_channel_results(r, i)) < 0)
				goto fail;
	/* the wheel model's predictions, from this run's [wheel] section */
	{
		struct wheel_mode m[RUN_MAX_PREDICTIONS];
		int nm = wheel_predict(&c->wheel, m, RUN_MAX_PREDICTIONS);

		for (int i = 0; i < nm; i++) {
			struct store_prediction sp = {
				.axial = m[i].axial, .n = m[i].n, .hub = m[i].hub,
				.torsion = m[i].torsion, .frequency_hz = m[i].frequency,
			};

			if ((rc = store_add_prediction(r->st, r->run_id, &sp)) < 0)
				goto fail;
		}
	}
	return store_commit_run(r->st, r->run_id, r->accepted, r->rejected);
fail:
	store_abort_run(r->st);
	r->run_id = 0;
	return rc;
}

/* run_execute's work, between overrides_open(on) and (off). */
static int stream(struct run *r)
{
	int rc;

	if ((rc = drv_start(r->drv)) < 0)
		return rc;
	if (pthread_create(&r->acq_thread, NULL, acq_main, r) != 0)
		return -EAGAIN;
	r->acq_started = true;
	if (strcmp(r->cfg->acq.driver, "replay") == 0 &&
	    pthread_create(&r->hash_thread, NULL, hash_main, r) == 0)
		r->hash_started = true;
	else
		r->hash_rc = -ENOTSUP;

	for (;;) {
		const float *frames;
		size_t n = ring_peek(r->ring, &frames, RUN_BATCH), fed;

		if ((rc = collect_gaps(r)) < 0) {	/* after the peek: they come before its frames */
			run_join(r);
			return rc;
		}
		if (atomic_load_explicit(&r->ov_req, memory_order_relaxed)) {
			serve_override(r);
			if (at_target(r))	/* an accept that reached it */
				break;
		}
		if (r->opts.stop && *r->opts.stop) {
			run_join(r);
			return -EINTR;
		}
		if (r->opts.finish && *r->opts.finish)
			break;
		if (n == 0) {
			if (atomic_load(&r->acq_done) && ring_get_fill(r->ring) == 0)
				break;
			nap(RUN_IDLE_US);
			continue;
		}
		rc = feed(r, frames, n, &fed);
		r->frames += fed;
		if (r->rec) {	/* exactly the frames the pipeline took */
			const float *c;

			ring_peek(r->cring, &c, n);
			record(r, c, fed);
			ring_consume(r->cring, n);
		}
		ring_consume(r->ring, n);
		if (rc < 0) {
			run_join(r);
			return rc;
		}
		if (rc == 1)
			break;
	}
	run_join(r);
	if (r->gap_pending && publish_gap(r))	/* the stream ended in a gap: a lost device */
		collect_gaps(r);
	if ((rc = atomic_load(&r->acq_status)) < 0)
		return rc;	/* the driver logged what went wrong; nothing is stored */
	if (!at_target(r) && detect_finish(r->det) == 1) {
		struct detect_hit dh;

		detect_get_hit(r->det, &dh);
		if ((rc = on_hit(r, &dh, NULL)) < 0)
			return rc;
	}
	if (r->hash_rc < 0 && r->hash_rc != -ENOTSUP)
		log_warn("%s: cannot hash the source file: %s", r->cfg->acq.file, strerror(-r->hash_rc));
	if (r->accepted == 0)
		log_warn("%s: no accepted hit: the run holds its verdicts but no spectra",
			 drv_get_source(r->drv));
	return 0;
}

int run_execute(struct run *r)
{
	int rc;

	overrides_open(r, true);
	rc = stream(r);
	overrides_open(r, false);
	return rc;
}

int run_save(struct run *r, struct store *st)
{
	r->st = st;
	return store_run(r);
}

/* ---- reprocessing ------------------------------------------------------ */

/* The static name of a stored verdict (or NULL): hit_rec keeps pointers. */
static const char *verdict_name(const char *text)
{
	static const char *const names[] = { "accepted", "double_hit", "overload", "truncated",
					     "not_used", "data_gap", "operator" };

	for (size_t i = 0; text && i < sizeof(names) / sizeof(names[0]); i++)
		if (strcmp(text, names[i]) == 0)
			return names[i];
	return NULL;
}

/* The parent's hits, collected before any record is read (one statement at a time). */
struct phits {
	size_t n, cap;
	struct {
		int index;
		int64_t frame;
		double time_s;
		bool truncated;
		const char *fixed;	/* a verdict kept: data_gap, an operator's */
		const char *overrode;
	} *h;
};

static int take_parent_hit(void *arg, const struct store_hit *h)
{
	struct phits *p = arg;

	if (p->n == p->cap) {
		size_t cap = p->cap ? 2 * p->cap : 256;
		void *n = realloc(p->h, cap * sizeof(*p->h));

		if (n == NULL)
			return -ENOMEM;
		p->h = n;
		p->cap = cap;
	}
	p->h[p->n].index = h->index;
	p->h[p->n].frame = h->sample_index;
	p->h[p->n].time_s = h->time_s;
	p->h[p->n].overrode = verdict_name(h->overrode);
	p->h[p->n].fixed = h->reason && strcmp(h->reason, "data_gap") == 0 ? "data_gap"
			 : !h->overrode ? NULL : h->accepted ? accept_fixed : verdict_name(h->reason);
	p->h[p->n++].truncated = h->reason && strcmp(h->reason, "truncated") == 0;
	return 0;
}

/* What the records were cut with must not change: name the first key that does. */
static const char *changed_key(const struct cfg *a, const struct cfg *b)
{
	if (a->acq.sample_rate != b->acq.sample_rate)
		return "[acquisition] sample_rate";
	if (a->acq.range_v != b->acq.range_v)
		return "[acquisition] range_v";
	if (a->an.block != b->an.block)
		return "[analysis] block";
	if (a->trig.pretrigger != b->trig.pretrigger)
		return "[trigger] pretrigger";
	if (a->nch != b->nch)
		return "[channel ...] sections";
	for (size_t i = 0; i < a->nch; i++)
		if (strcmp(a->ch[i].name, b->ch[i].name) != 0 || a->ch[i].index != b->ch[i].index ||
		    a->ch[i].kind != b->ch[i].kind || a->ch[i].sensitivity != b->ch[i].sensitivity)
			return "[channel ...] index or sensitivity";
	return NULL;
}

int run_create_reprocess(struct run **out, const struct cfg *c, const struct cfg *parent_cfg,
			 struct store *st, int64_t parent)
{
	struct run *r;
	const char *key;
	int rc;

	if ((key = changed_key(c, parent_cfg)) != NULL) {
		log_err("reprocess: %s cannot change: the stored records were cut with it", key);
		return -EINVAL;
	}
	if ((r = run_alloc(c)) == NULL)
		return -ENOMEM;
	r->reprocess = true;
	r->st = st;
	if ((rc = store_get_run(st, parent, &r->parent)) < 0) {
		if (rc == -ENOENT)
			log_err("no run %lld in the database", (long long)parent);
		goto fail;
	}
	if ((rc = run_build_analysis(r)) < 0)
		goto fail;
	*out = r;
	return 0;
fail:
	run_destroy(r);
	return rc;
}

int run_execute_reprocess(struct run *r)
{
	struct phits ph = { 0 };
	int rc;

	if ((rc = store_foreach_hit(r->st, r->parent.id, take_parent_hit, &ph)) < 0)
		goto out;
	for (size_t i = 0; i < ph.n; i++) {
		struct detect_hit dh = {
			.trigger_frame = (uint64_t)ph.h[i].frame, .time_s = ph.h[i].time_s,
			.truncated = ph.h[i].truncated,
		};

		if (!dh.truncated) {
			for (size_t ch = 0; ch < r->nch; ch++) {
				rc = store_get_record(r->st, r->parent.id, ph.h[i].index, (int)ch,
						      &dh.start_frame, r->recbuf + ch * r->block, r->block);
				if (rc == -ENOENT)
					log_err("run %lld kept no record of hit %d ([store] keep_records was off)",
						(long long)r->parent.id, ph.h[i].index);
				if (rc < 0)
					goto out;
			}
			dh.data = r->recbuf;
		}
		/* a record across a gap stays rejected, an operator's verdict stays */
		if ((rc = on_hit(r, &dh, ph.h[i].fixed)) < 0)
			goto out;
		r->hits[r->nhits - 1].overrode = ph.h[i].overrode;
	}
	r->frames = (uint64_t)r->parent.frames;
out:
	free(ph.h);
	return rc;
}

void run_get_live(struct run *r, struct run_live *live)
{
	live->device_lost = atomic_load(&r->lost);
	live->gaps = atomic_load(&r->gaps_begun);
	live->overruns = atomic_load(&r->overruns);
	live->overrun_frames = atomic_load(&r->overrun_frames);
}

void run_get_result(const struct run *r, struct run_result *res)
{
	res->run_id = r->run_id;
	res->frames = r->frames;
	res->hits = (int)r->nhits;
	res->accepted = r->accepted;
	res->rejected = r->rejected;
	res->hit_ms_mean = r->timed ? r->hit_ms_sum / r->timed : 0;
	res->hit_ms_max = r->hit_ms_max;
	res->recording = r->recorded;
}

/*
 * run.c - the pipeline for one run (see run.h).
 *
 * Order of work:
 *   run_create  1. driver, acquisition (rings), detector, verdict, saver, recording
 *   run_execute 2. start the acquisition (run_acq.h)
 *               3. consume the frames: detector -> verdict -> averages, records kept
 *   run_store   4. finish the recording, then the results as rows (run_save.h)
 */
#include "run.h"
#include "run_int.h"
#include "cfg.h"
#include "detect.h"
#include "drv.h"
#include "level.h"
#include "log.h"
#include "quantity.h"
#include "rec.h"
#include "recblob.h"
#include "run_save.h"
#include "spec.h"

#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define RUN_RING_BYTES (4u << 20)	/* 4 MiB: 10 s of 2 channels at 51.2 kS/s (live) */
#define RUN_FILE_RING_BYTES (1u << 20)	/* a file waits for room: 2.5 s of 2 channels */
#define RUN_BATCH 65536			/* frames per ring read at most */

/* ---- lifecycle --------------------------------------------------------- */

/* How the driver's counts became its values, into conv [nch]; NULL when it has none. */
static const struct recblob_conv *counts(const struct drv *d, struct recblob_conv *conv)
{
	for (size_t i = 0; i < drv_get_channels(d); i++) {
		struct drv_conversion dc;

		if (drv_get_conversion(d, i, &dc) < 0)
			return NULL;
		conv[i] = (struct recblob_conv){ .valid = true, .offset = dc.offset, .vpc = dc.vpc,
						 .range = dc.range, .gain = dc.gain };
	}
	return conv;
}

int run_create(struct run **out, const struct cfg *c, const struct run_opts *o)
{
	struct run *r = calloc(1, sizeof(*r));
	struct detect_params dp;
	struct verdict_params vp;
	struct run_acq_params ap;
	struct recblob_conv conv[CFG_MAX_CHANNELS];
	int rc;

	if (r == NULL)
		return -ENOMEM;
	r->cfg = c;
	r->opts = *o;
	r->nch = c->nch;
	r->block = c->an.block;
	pthread_mutex_init(&r->ov.mu, NULL);
	pthread_cond_init(&r->ov.cv, NULL);
	atomic_init(&r->ov.req, 0);
	atomic_init(&r->done, 0);
	atomic_init(&r->judged, 0);
	if ((rc = drv_open(&r->drv, c, o->realtime)) < 0)
		goto fail;
	r->rate = drv_get_rate(r->drv);
	dp = (struct detect_params){
		.nch = r->nch, .trig_ch = (size_t)c->trig.ch, .level = c->trig.level,
		.block = r->block, .pre = (size_t)llround(c->trig.pretrigger * c->acq.sample_rate),
		.holdoff = (size_t)llround(c->trig.holdoff * r->rate), .rate = r->rate,
	};
	verdict_params_init(&vp, c, o->overrides);
	vp.spec.rate = r->rate;
	memcpy(r->full_scale, vp.full_scale, sizeof(r->full_scale));
	if ((rc = detect_create(&r->det, &dp)) < 0 || (rc = verdict_create(&r->v, &vp)) < 0 ||
	    (rc = run_save_create(&r->save, c, counts(r->drv, conv))) < 0 ||
	    (o->overrides && (rc = run_int_view_buffers(r, &vp)) < 0))
		goto fail;
	if (o->record && (rc = rec_open(&r->rec, o->record, c, r->drv, o->wheel)) < 0)
		goto fail;
	ap = (struct run_acq_params){
		.drv = r->drv, .nch = r->nch, .rec = r->rec,
		.live = o->realtime || strcmp(c->acq.driver, "replay") != 0,
		.hash_fd = drv_get_fd(r->drv), .hash_path = c->acq.file,
	};
	ap.ring_frames = o->ring_frames ? o->ring_frames
			 : (ap.live ? RUN_RING_BYTES : RUN_FILE_RING_BYTES) / (sizeof(float) * r->nch);
	if ((rc = run_acq_create(&r->acq, &ap)) < 0)
		goto fail;
	*out = r;
	return 0;
fail:
	if (rc == -ENOMEM)	/* the allocations' own failures say nothing */
		log_err("out of memory building the pipeline (about %zu MiB for %zu channels x %zu "
			"frames)", c->nch * c->an.block * CFG_BYTES_PER_SAMPLE >> 20, c->nch, c->an.block);
	run_destroy(r);
	return rc;
}

void run_destroy(struct run *r)
{
	if (r == NULL)
		return;
	run_acq_destroy(r->acq);	/* stops the threads first */
	if (r->rec) {
		log_info("%s: recording discarded with its session", rec_get_path(r->rec));
		rec_close(r->rec, false);
	}
	drv_close(r->drv);
	detect_destroy(r->det);
	verdict_destroy(r->v);
	run_save_destroy(r->save);
	run_int_view_free(r);
	pthread_mutex_destroy(&r->ov.mu);
	pthread_cond_destroy(&r->ov.cv);
	free(r);
}

/* ---- per hit ------------------------------------------------------------ */

static double mono_ms(void)
{
	struct timespec t;

	clock_gettime(CLOCK_MONOTONIC, &t);
	return 1e3 * (double)t.tv_sec + 1e-6 * (double)t.tv_nsec;
}

void run_int_tell(struct run *r, int idx, bool override)
{
	const struct verdict_hit *h = verdict_get_hit(r->v, (size_t)idx - 1);
	struct run_hit_event ev = {
		.index = idx, .time_s = h->time_s, .verdict = h->kind, .ratio = h->ratio,
		.accepted = verdict_get_accepted(r->v), .rejected = verdict_get_rejected(r->v),
		.override = override, .overrode = override ? h->overrode : VERDICT_NONE,
	};

	if (r->opts.on_hit)
		r->opts.on_hit(r->opts.on_hit_arg, &ev);
}

/* One complete (or truncated) record: kept, judged, averaged. fixed: a verdict known before. */
static int on_hit(struct run *r, const struct detect_hit *dh, enum verdict_kind fixed)
{
	double t0 = mono_ms(), ms;	/* the record is complete: the verdict's latency starts */
	long kept = -1;
	int idx;

	if (!dh->truncated && (kept = run_save_keep(r->save, dh->data)) < -1)
		return (int)kept;
	if ((idx = verdict_add(r->v, dh, fixed, VERDICT_NONE, kept)) < 0)
		return idx;
	atomic_store_explicit(&r->judged, idx, memory_order_relaxed);
	ms = mono_ms() - t0;
	if (verdict_get_hit(r->v, (size_t)idx - 1)->kind == VERDICT_ACCEPTED)
		run_save_accepted(r->save, kept, dh->data);
	if (!dh->truncated) {
		r->hit_ms_sum += ms;
		r->hit_ms_max = ms > r->hit_ms_max ? ms : r->hit_ms_max;
		r->timed++;
	}
	{
		const struct verdict_hit *h = verdict_get_hit(r->v, (size_t)idx - 1);

		log_debug("hit %d at %.4f s: %s (second impact: ratio %.3f at %.2f ms, score %.2f; "
			  "judged in %.2f ms)", idx, h->time_s, verdict_name(h->kind), h->ratio,
			  h->second_ms, h->score, ms);
	}
	run_int_tell(r, idx, false);
	return 0;
}

/* ---- the stream --------------------------------------------------------- */

static bool flag(atomic_int *f)
{
	return f && atomic_load(f);
}

/* Has the run what it came for (stop_at_target)? */
static bool at_target(const struct run *r)
{
	return r->opts.stop_at_target && verdict_at_target(r->v);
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
			rc = on_hit(r, &dh, run_acq_spans_gap(r->acq, dh.start_frame, r->block)
						    ? VERDICT_DATA_GAP
					    : run_acq_conversion_changed(r->acq, dh.start_frame)
						    ? VERDICT_CONVERSION_CHANGED : VERDICT_NONE);
			if (rc == 0 && (at_target(r) || flag(r->opts.finish)))
				rc = 1;
		}
	}
	*fed = off;
	return rc;
}

/* Consume the frames until the stream ends, the target, finish or stop. 0, 1 or <0. */
static int consume(struct run *r)
{
	for (;;) {
		const float *frames;
		long n = run_acq_peek(r->acq, &frames, RUN_BATCH);
		size_t fed;
		int rc;

		if (n < 0)
			return (int)n;
		if (atomic_load_explicit(&r->ov.req, memory_order_relaxed)) {
			run_int_serve_override(r);
			if (at_target(r))	/* an accept that reached it */
				return 0;
		}
		if (flag(r->opts.stop))
			return -EINTR;
		if (flag(r->opts.finish))
			return 0;
		if (n == 0) {
			if (run_acq_drained(r->acq))
				return 0;
			run_acq_idle(r->acq);
			continue;
		}
		rc = feed(r, frames, (size_t)n, &fed);
		if (r->level)
			level_push(r->level, frames, fed);
		r->frames += fed;
		atomic_store_explicit(&r->done, r->frames, memory_order_relaxed);
		run_acq_consume(r->acq, (size_t)n, fed);
		if (rc != 0)
			return rc < 0 ? rc : 0;
	}
}

/* run_execute's work, between run_int_overrides_open(on) and (off). */
static int stream(struct run *r)
{
	int rc;

	if ((rc = run_acq_start(r->acq)) < 0)
		return rc;
	rc = consume(r);
	run_acq_stop(r->acq);
	if (rc < 0)
		return rc;
	if ((rc = run_acq_finish(r->acq)) < 0)
		return rc;	/* the driver logged what went wrong; nothing is stored */
	if (!at_target(r) && detect_finish(r->det) == 1) {
		struct detect_hit dh;

		detect_get_hit(r->det, &dh);
		if ((rc = on_hit(r, &dh, VERDICT_NONE)) < 0)
			return rc;
	}
	if (verdict_get_accepted(r->v) == 0)
		log_warn("%s: no accepted hit: the run holds its verdicts but no spectra",
			 drv_get_source(r->drv));
	return 0;
}

int run_execute(struct run *r)
{
	time_t now = time(NULL);
	struct tm tm;
	int rc;

	gmtime_r(&now, &tm);	/* the measurement's start, stored with it */
	strftime(r->started_at, sizeof(r->started_at), "%Y-%m-%dT%H:%M:%SZ", &tm);
	run_int_overrides_open(r, true);
	rc = stream(r);
	run_int_overrides_open(r, false);
	return rc;
}

int run_store(struct run *r, struct store *st)
{
	struct run_save_meta m = {
		.wheel = r->opts.wheel, .operator_ = r->opts.operator_, .notes = r->opts.notes,
		.source = drv_get_source(r->drv), .source_sha256 = run_acq_get_sha256(r->acq),
		.sample_rate = r->rate, .frames = r->frames, .recording = r->recorded,
		.lock = r->opts.store_lock, .started_at = r->started_at,
	};
	int rc;

	if (r->rec) {		/* finished before the run that names it is stored */
		char path[CFG_PATH_MAX];
		bool failed = run_acq_record_failed(r->acq);

		snprintf(path, sizeof(path), "%s", rec_get_path(r->rec));
		if (rec_close(r->rec, !failed) == 0 && !failed)
			snprintf(r->recorded, sizeof(r->recorded), "%s", path);
		else
			log_warn("%s: the session's recording is incomplete: removed", path);
		r->rec = NULL;
	}
	m.gaps = run_acq_get_gaps(r->acq, &m.ngaps);
	if ((rc = run_save_write(r->save, st, r->v, &m, &r->run_id)) < 0)
		r->run_id = 0;
	return rc;
}

void run_get_live(struct run *r, struct run_acq_live *live)
{
	run_acq_get_live(r->acq, live);
}

int run_get_level(struct run *r, struct level_snapshot *out)
{
	if (r->level == NULL)
		return -ENOTSUP;
	level_get(r->level, out);
	return 0;
}

void run_get_progress(struct run *r, struct run_progress *p)
{
	p->frames = atomic_load_explicit(&r->done, memory_order_relaxed);
	p->hits = atomic_load_explicit(&r->judged, memory_order_relaxed);
	p->length = drv_get_length(r->drv);
}

void run_get_result(const struct run *r, struct run_result *res)
{
	res->run_id = r->run_id;
	res->frames = r->frames;
	res->hits = (int)verdict_get_count(r->v);
	res->accepted = verdict_get_accepted(r->v);
	res->rejected = verdict_get_rejected(r->v);
	res->hit_ms_mean = r->timed ? r->hit_ms_sum / r->timed : 0;
	res->hit_ms_max = r->hit_ms_max;
	res->recording = r->recorded;
}

/*
 * run_int.h - what run.c and run_view.c share, and nothing else includes:
 * the run's state, and the calls between the pipeline and the operator's
 * side (overrides and views, answered by the processing thread between
 * batches).
 */
#ifndef IMPACTD_RUN_INT_H
#define IMPACTD_RUN_INT_H

#include "cfg.h"
#include "run.h"
#include "run_acq.h"

#include <complex.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stdint.h>

#define RUN_OVERRIDE_WAIT_S 5		/* run_override waits this long for an answer */

struct verdict_params;

/*
 * An operator's override, asked on another thread and served by the
 * processing thread between batches. Each request takes the next sequence
 * number; the answer names the number it answers, so a late answer never
 * reaches the next request.
 */
struct override {
	pthread_mutex_t mu;
	pthread_cond_t cv;
	atomic_int req;			/* 1: a request waits (accept says which): the processing side's cue */
	/* under mu */
	bool open;			/* run_execute is processing */
	unsigned asked, answered;	/* sequence numbers */
	unsigned withdrawn;		/* a request its caller stopped waiting for */
	bool accept;			/* the request asked */
	int index;			/* of the hit, 1-based; 0: the last */
	struct view *view;		/* not NULL: show the hit there, no override */
	int rc;				/* the answer to `answered` */
	char msg[160];
};

struct run {
	const struct cfg *cfg;
	struct run_opts opts;
	struct drv *drv;
	struct run_acq *acq;
	struct detect *det;
	struct verdict *v;
	struct run_save *save;
	struct rec *rec;		/* the session's raw recording, or NULL */
	struct spec *one;		/* with overrides: one hit's spectrum, for run_view */
	struct level *level;		/* with overrides: the live level (run_get_level) */
	float *viewrec;			/* with overrides: its record [nch * block] */
	double *amp_hit, *amp_avg;	/* with overrides: [nb] */
	double complex *frf;		/* with overrides: the average's H1 [nb] */
	double *coh, *floor_;		/* with overrides: its coherence, a noise floor [nb] */
	double full_scale[CFG_MAX_CHANNELS];	/* per channel, physical units */
	struct override ov;
	size_t nch, block;
	double rate;
	double hit_ms_sum, hit_ms_max;	/* verdict + averages, per judged hit */
	int timed;
	int64_t run_id;
	uint64_t frames;
	atomic_uint_fast64_t done;	/* = frames, for run_get_progress */
	atomic_int judged;		/* hits judged, for run_get_progress */
	char recorded[CFG_PATH_MAX];	/* the recording stored with the run, "" = none */
	char started_at[32];		/* ISO 8601 UTC: when run_execute began reading */
};

/* What run_view needs, made once (run_create): a spectrum for one hit and its buffers. 0 or -errno. */
int run_int_view_buffers(struct run *r, const struct verdict_params *vp);
/* Free them; each may be absent. */
void run_int_view_free(struct run *r);
/* Processing thread: answer the pending request, if any. */
void run_int_serve_override(struct run *r);
/* The processing loop starts (on) or ends (off): a request left unanswered is refused. */
void run_int_overrides_open(struct run *r, bool on);
/* Hit idx's verdict, to the run's on_hit (processing thread). */
void run_int_tell(struct run *r, int idx, bool override);

#endif

/*
 * run_view.c - a run's operator side (see run.h, run_int.h): overrides and
 * the views of its hits, asked on another thread and answered by the
 * processing thread between batches.
 *
 * Each request takes the next sequence number; the answer names the
 * number it answers, so a late answer never reaches the next request. A
 * view shows the hit's record and spectrum, the running average's, and
 * what the average shows: its peaks and antiresonances (found as the
 * stored run's are), with a hammer its H1, coherence and the force's
 * usable band, and the model's frequencies.
 */
#include "run_int.h"

#include "level.h"
#include "log.h"
#include "peaks.h"
#include "quantity.h"
#include "run_save.h"
#include "spec.h"
#include "verdict.h"
#include "view.h"
#include "wheel.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

int run_int_view_buffers(struct run *r, const struct verdict_params *vp)
{
	size_t nb = r->block / 2 + 1;
	int rc = spec_create(&r->one, &vp->spec);

	if (rc < 0 || (rc = level_create(&r->level, r->nch, r->rate)) < 0)
		return rc;
	if ((r->viewrec = malloc(sizeof(float) * r->nch * r->block)) == NULL ||
	    (r->amp_hit = malloc(sizeof(double) * nb)) == NULL ||
	    (r->amp_avg = malloc(sizeof(double) * nb)) == NULL ||
	    (r->frf = malloc(sizeof(double complex) * nb)) == NULL ||
	    (r->coh = malloc(sizeof(double) * nb)) == NULL ||
	    (r->floor_ = malloc(sizeof(double) * nb)) == NULL)
		return -ENOMEM;
	return 0;
}

void run_int_view_free(struct run *r)
{
	spec_destroy(r->one);
	level_destroy(r->level);
	free(r->viewrec);
	free(r->amp_hit);
	free(r->amp_avg);
	free(r->frf);
	free(r->coh);
	free(r->floor_);
}

/*
 * What the running average shows of channel c (its amplitude in
 * r->amp_avg): with a hammer its H1 and coherence, or the force's usable
 * band; its peaks and antiresonances, found as the stored run's are.
 */
static void fill_average(struct run *r, const struct spec *avg, size_t c, struct view *out, size_t nb)
{
	const struct cfg *cf = r->cfg;
	bool frf = cf->force_ch >= 0;
	struct peaks_item it[VIEW_PEAKS];
	struct peaks_params pp = {
		.df = spec_get_df(avg), .fmin = cf->an.fmin, .fmax = cf->an.fmax,
		.prominence_db = cf->an.peak_prominence_db, .decay_rate = spec_get_decay_rate(avg),
	};
	int n;

	if ((int)c == cf->force_ch) {	/* no FRF of its own: its usable band */
		for (size_t b = 0; b < VIEW_POINTS; b++)
			out->h1[c][b] = out->coh[c][b] = NAN;
		view_fill_band(out, r->amp_avg, nb);
		return;
	}
	if (frf) {
		spec_get_h1(avg, c, r->frf);
		spec_get_coherence(avg, c, r->coh);
		for (size_t k = 0; k < nb; k++)
			r->amp_hit[k] = cabs(r->frf[k]);	/* the hit's own is drawn already */
		view_fill_frf(out, c, r->amp_hit, r->coh, nb);
	}
	spec_get_noise_floor(avg, c, frf, r->floor_);
	n = peaks_find(frf ? r->amp_hit : r->amp_avg, r->floor_, nb, &pp, it, VIEW_PEAKS);
	for (int i = 0; i < n; i++)
		out->peak[c][i] = (struct view_peak){ it[i].kind == PEAKS_ANTI, it[i].frequency,
						     it[i].level_db, it[i].damping };
	out->npeaks[c] = n > 0 ? (size_t)n : 0;
}

/* Hit idx (0: the last) shown in *out: its record, its spectrum, the average's. */
static int fill_view(struct run *r, int idx, struct view *out, char *msg, size_t len)
{
	const struct spec *avg = verdict_get_spec(r->v);
	size_t n = verdict_get_count(r->v), nb = r->block / 2 + 1;
	const struct verdict_hit *h;
	int rc;

	if (idx == 0)
		idx = (int)n;
	if (idx < 1 || (size_t)idx > n) {
		snprintf(msg, len, n ? "no hit %d in this session (it has %zu)" : "no hit yet in this session",
			 idx, n);
		return -ENOENT;
	}
	h = verdict_get_hit(r->v, (size_t)idx - 1);
	if (h->record < 0 || (rc = run_save_get_record(r->save, h->record, r->viewrec)) < 0) {
		snprintf(msg, len, "hit %d has no record to show (%s)", idx,
			 h->kind == VERDICT_TRUNCATED ? "truncated" : "records are not kept");
		return -ENOENT;
	}
	spec_reset(r->one);
	spec_add(r->one, r->viewrec);
	*out = (struct view){
		.index = idx, .verdict = verdict_name(h->kind), .time_s = h->time_s, .ratio = h->ratio,
		.second_ms = h->second_ms, .rate = r->rate, .block = r->block,
		.pre = (size_t)llround(r->cfg->trig.pretrigger * r->rate), .df = spec_get_df(r->one),
		.fmax = r->cfg->an.fmax, .nch = r->nch, .band_hz = NAN,
		.force_ch = r->cfg->force_ch,
	};
	{
		struct wheel_mode m[VIEW_PREDICTIONS];
		int np = wheel_predict(&r->cfg->wheel, m, VIEW_PREDICTIONS);

		for (int i = 0; i < np; i++)
			out->pred[out->npred++] = (struct view_prediction){ m[i].axial, m[i].n,
									    m[i].frequency };
	}
	for (size_t c = 0; c < r->nch; c++) {
		bool force = (int)c == r->cfg->force_ch;

		out->name[c] = r->cfg->ch[c].name;
		out->unit[c] = quantity_get(force ? QUANTITY_FORCE : QUANTITY_ACCELERATION)->unit;
		out->peak_fraction[c] = h->has_peak ? h->peak[c] / r->full_scale[c] : NAN;
		spec_get_amplitude(r->one, c, r->amp_hit);
		rc = spec_get_count(avg) > 0 ? spec_get_amplitude(avg, c, r->amp_avg) : -1;
		view_fill(out, c, r->viewrec + c * r->block, r->amp_hit, rc < 0 ? NULL : r->amp_avg, nb);
		if (rc == 0)
			fill_average(r, avg, c, out, nb);
	}
	return idx;
}

/* verdict's way to a kept record (verdict_override_hit). */
static int kept_record(void *arg, long record, float *rec)
{
	return run_save_get_record(arg, record, rec);
}

void run_int_serve_override(struct run *r)
{
	char msg[sizeof(r->ov.msg)];
	struct view *view;
	unsigned seq;
	bool accept, withdrawn;
	int rc, idx;

	if (atomic_exchange(&r->ov.req, 0) == 0)
		return;
	pthread_mutex_lock(&r->ov.mu);
	seq = r->ov.asked;
	accept = r->ov.accept;
	idx = r->ov.index;
	view = r->ov.view;
	withdrawn = seq == r->ov.withdrawn;	/* nobody waits for it */
	pthread_mutex_unlock(&r->ov.mu);
	if (withdrawn)
		return;
	if (view) {
		rc = fill_view(r, idx, view, msg, sizeof(msg));
	} else {
		rc = idx == 0 ? verdict_override(r->v, accept, msg, sizeof(msg))
		     : verdict_override_hit(r->v, idx, accept, kept_record, r->save, msg, sizeof(msg));
	}
	if (rc > 0 && !view) {
		log_info("hit %d %s by the operator", rc, accept ? "accepted" : "rejected");
		run_int_tell(r, rc, true);
	}
	pthread_mutex_lock(&r->ov.mu);
	r->ov.rc = rc;
	memcpy(r->ov.msg, msg, sizeof(msg));
	r->ov.answered = seq;
	pthread_cond_broadcast(&r->ov.cv);
	pthread_mutex_unlock(&r->ov.mu);
}

void run_int_overrides_open(struct run *r, bool on)
{
	pthread_mutex_lock(&r->ov.mu);
	r->ov.open = on;
	if (!on && r->ov.answered != r->ov.asked) {
		atomic_store(&r->ov.req, 0);
		r->ov.rc = -ECANCELED;
		snprintf(r->ov.msg, sizeof(r->ov.msg), "the session is ending");
		r->ov.answered = r->ov.asked;
		pthread_cond_broadcast(&r->ov.cv);
	}
	pthread_mutex_unlock(&r->ov.mu);
}

/* Ask the processing thread: an override, or (view) a hit to show. */
static int ask(struct run *r, int index, bool accept, struct view *view, char *msg, size_t len);

int run_override(struct run *r, int index, bool accept, char *msg, size_t len)
{
	return ask(r, index, accept, NULL, msg, len);
}

int run_view(struct run *r, int index, struct view *out, char *msg, size_t len)
{
	if (!r->opts.overrides) {
		snprintf(msg, len, "this run shows no hit");
		return -ENOTSUP;
	}
	return ask(r, index, false, out, msg, len);
}

static int ask(struct run *r, int index, bool accept, struct view *view, char *msg, size_t len)
{
	struct timespec until;
	unsigned seq;
	int rc = 0;

	if (!r->opts.overrides) {
		snprintf(msg, len, "this run takes no override");
		return -ENOTSUP;
	}
	clock_gettime(CLOCK_REALTIME, &until);
	until.tv_sec += RUN_OVERRIDE_WAIT_S;
	pthread_mutex_lock(&r->ov.mu);
	if (!r->ov.open) {
		pthread_mutex_unlock(&r->ov.mu);
		snprintf(msg, len, "the session is ending");
		return -ECANCELED;
	}
	seq = ++r->ov.asked;
	r->ov.accept = accept;
	r->ov.index = index;
	r->ov.view = view;
	atomic_store(&r->ov.req, 1);
	if (r->acq)
		run_acq_wake(r->acq);	/* an armed, idle session answers now */
	while (r->ov.answered != seq && rc == 0)
		rc = pthread_cond_timedwait(&r->ov.cv, &r->ov.mu, &until);
	if (r->ov.answered == seq) {
		rc = r->ov.rc;
		snprintf(msg, len, "%s", r->ov.msg);
	} else {
		/* withdrawn: not served if not begun; a late answer names seq, awaited by none */
		r->ov.withdrawn = seq;
		atomic_store(&r->ov.req, 0);
		rc = -ETIMEDOUT;
		snprintf(msg, len, "the session did not answer");
	}
	pthread_mutex_unlock(&r->ov.mu);
	return rc;
}

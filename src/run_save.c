/*
 * run_save.c - a run's results as rows, in one transaction (see run_save.h).
 *
 * Order of work in run_save_write:
 *   1. compute: every spectrum of every channel, the noise floors, the
 *      peaks, the predictions, the configuration snapshot; then start the
 *      modes' fit (fit.h: from H1, or from the accepted records' sums) on
 *      a thread of its own;
 *   2. write, in one transaction: run, channels, hits and their records,
 *      gaps, spectra and peaks channel by channel, predictions, while the
 *      fit runs; then, once it is done, the modes.
 */
#include "run_save.h"
#include "run_acq.h"
#include "cfg.h"
#include "fit.h"
#include "keep.h"
#include "log.h"
#include "peaks.h"
#include "quantity.h"
#include "spec.h"
#include "store.h"
#include "thread.h"
#include "verdict.h"
#include "version.h"
#include "wheel.h"

#include <complex.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define SAVE_MAX_PEAKS 512		/* per channel */
#define SAVE_CFG_TEXT 16384		/* bytes of configuration snapshot */
#define SAVE_MAX_PREDICTIONS 1024	/* wheel model modes per run (modes <= 200: 3 per n) */
#define SAVE_ROWS_PER_CH 4		/* a response with a hammer: A, H2, receptance H1, H1 */

/* One spectrum to store: a quantity of a channel. */
struct row {
	const struct quantity *q;
	size_t ch;
	double *mag, *phase;		/* [nb]; phase NULL unless q->is_complex */
};

/* One channel's results. */
struct chan {
	int nrows;
	struct row rows[SAVE_ROWS_PER_CH];
	double *coh;			/* [nb] with a hammer, else NULL */
	double noise_floor;		/* amplitude noise floor [unit/Hz], NaN if unknown */
	struct peaks_item *items;	/* [SAVE_MAX_PEAKS] */
	int npeaks;
};

struct run_save {
	const struct cfg *cfg;
	size_t nch, block, nb;
	struct keep *keep;		/* raw records of the hits, until the run is written */
	float *recbuf;			/* [nch * block] one record read back */
	struct chan ch[CFG_MAX_CHANNELS];
	double *floor_;			/* [nb] scratch */
	double complex *frf;		/* [nb] scratch */
	struct wheel_mode pred[SAVE_MAX_PREDICTIONS];
	int npred;
	char *cfgtext;			/* [SAVE_CFG_TEXT] */
	struct fit *fit;		/* NULL: no modes for such runs (a record with no free decay) */
	struct fit_result *modes;
	size_t nsummed;			/* records run_save_accepted put in fit's sums */
};

static double *alloc_bins(size_t nb)
{
	return malloc(sizeof(double) * nb);
}

int run_save_create(struct run_save **out, const struct cfg *c, const struct recblob_conv *conv)
{
	struct run_save *s = calloc(1, sizeof(*s));
	bool frf = c->force_ch >= 0;

	if (s == NULL)
		return -ENOMEM;
	s->cfg = c;
	s->nch = c->nch;
	s->block = c->an.block;
	s->nb = s->block / 2 + 1;
	if ((s->floor_ = alloc_bins(s->nb)) == NULL ||
	    (s->frf = malloc(sizeof(double complex) * s->nb)) == NULL ||
	    (s->cfgtext = malloc(SAVE_CFG_TEXT)) == NULL ||
	    (s->recbuf = malloc(sizeof(float) * s->nch * s->block)) == NULL)
		goto nomem;
	for (size_t i = 0; i < s->nch; i++) {
		static const enum quantity_id response[] = { QUANTITY_ACCELERATION,
			QUANTITY_ACCELERANCE_H2, QUANTITY_RECEPTANCE_H1, QUANTITY_ACCELERANCE_H1 };
		struct chan *ch = &s->ch[i];
		bool force = (int)i == c->force_ch;
		int n = force ? 1 : frf ? SAVE_ROWS_PER_CH : 1;

		for (int k = 0; k < n; k++) {
			struct row *r = &ch->rows[ch->nrows++];

			r->q = quantity_get(force ? QUANTITY_FORCE : response[k]);
			r->ch = i;
			if ((r->mag = alloc_bins(s->nb)) == NULL ||
			    (r->q->is_complex && (r->phase = alloc_bins(s->nb)) == NULL))
				goto nomem;
		}
		if ((!force && frf && (ch->coh = alloc_bins(s->nb)) == NULL) ||
		    (!force && (ch->items = malloc(sizeof(*ch->items) * SAVE_MAX_PEAKS)) == NULL))
			goto nomem;
	}
	{
		struct fit_params fp = {
			.nch = s->nch, .force_ch = c->force_ch, .block = s->block,
			.pre = (size_t)llround(c->trig.pretrigger * c->acq.sample_rate),
			.rate = c->acq.sample_rate, .fmin = c->an.fmin, .fmax = c->an.fmax,
		};
		int rc = fit_create(&s->fit, &fp);

		if (rc == -ENOMEM || (s->modes = malloc(sizeof(*s->modes))) == NULL)
			goto nomem;
		if (rc < 0)
			log_debug("no modal fit for these runs: a record holds no free decay");
	}
	if (c->store.keep_records) {
		int rc = keep_create(&s->keep, s->nch, s->block, c->acq.sample_rate, conv);

		if (rc < 0) {
			run_save_destroy(s);
			return rc;
		}
	}
	*out = s;
	return 0;
nomem:
	run_save_destroy(s);
	return -ENOMEM;
}

void run_save_destroy(struct run_save *s)
{
	if (s == NULL)
		return;
	for (size_t i = 0; i < CFG_MAX_CHANNELS; i++) {
		for (int k = 0; k < s->ch[i].nrows; k++) {
			free(s->ch[i].rows[k].mag);
			free(s->ch[i].rows[k].phase);
		}
		free(s->ch[i].coh);
		free(s->ch[i].items);
	}
	keep_destroy(s->keep);
	free(s->recbuf);
	free(s->floor_);
	free(s->frf);
	free(s->cfgtext);
	fit_destroy(s->fit);
	free(s->modes);
	free(s);
}

long run_save_keep(struct run_save *s, const float *rec)
{
	return s->keep ? keep_put(s->keep, rec) : -1;
}

int run_save_get_record(struct run_save *s, long idx, float *rec)
{
	int rc;

	if (s->keep == NULL)
		return -ENOENT;
	if ((rc = keep_flush(s->keep)) < 0)
		return rc;
	return keep_decode(s->keep, idx, rec);
}

void run_save_accepted(struct run_save *s, long idx, const float *rec)
{
	if (s->fit == NULL || s->keep == NULL || idx < 0 || s->cfg->force_ch >= 0)
		return;
	fit_add_record(s->fit, rec);
	s->nsummed++;
}

long run_save_keep_blob(struct run_save *s, const void *blob, size_t len)
{
	return s->keep ? keep_put_blob(s->keep, blob, len) : -1;
}

/* ---- 1. compute --------------------------------------------------------- */

/* An FRF as a row: magnitude and phase of H, or of H/(-w^2) for a receptance. */
static void frf_row(struct run_save *s, const struct spec *sp, struct row *r)
{
	double df = spec_get_df(sp);
	bool receptance = r->q->id == QUANTITY_RECEPTANCE_H1;

	if (r->q->id == QUANTITY_ACCELERANCE_H2)
		spec_get_h2(sp, r->ch, s->frf);
	else
		spec_get_h1(sp, r->ch, s->frf);
	for (size_t k = 0; k < s->nb; k++) {
		double w = 2.0 * M_PI * df * (double)k;
		double complex h = receptance ? (k ? s->frf[k] / (-w * w) : NAN) : s->frf[k];

		r->mag[k] = cabs(h);
		r->phase[k] = carg(h) * 180.0 / M_PI;
	}
}

/* Every spectrum of channel i, and its peaks. */
static int compute_channel(struct run_save *s, const struct spec *sp, size_t i)
{
	const struct cfg *c = s->cfg;
	struct chan *ch = &s->ch[i];
	bool frf = c->force_ch >= 0;
	const double *searched = ch->rows[ch->nrows - 1].mag;	/* |H1| with a hammer, else A */
	struct peaks_params pp = {
		.df = spec_get_df(sp), .fmin = c->an.fmin, .fmax = c->an.fmax,
		.prominence_db = c->an.peak_prominence_db, .decay_rate = spec_get_decay_rate(sp),
	};

	for (int k = 0; k < ch->nrows; k++) {
		struct row *r = &ch->rows[k];

		if (r->q->is_complex)
			frf_row(s, sp, r);
		else
			spec_get_amplitude(sp, i, r->mag);
	}
	if ((int)i == c->force_ch)
		return 0;
	if (frf)
		spec_get_coherence(sp, i, ch->coh);
	spec_get_noise_floor(sp, i, frf, s->floor_);
	ch->npeaks = peaks_find(searched, s->floor_, s->nb, &pp, ch->items, SAVE_MAX_PEAKS);
	return ch->npeaks < 0 ? ch->npeaks : 0;
}

/*
 * Do the sums run_save_accepted made hold exactly v's accepted hits? Each
 * accepted hit was summed as it was judged, in hit order; only an
 * operator's override moves a judged hit to the other side, and it leaves
 * its mark (overrode). So: no override stands, and as many were summed as
 * are accepted (a reprocessing sums none).
 */
static bool sums_current(const struct run_save *s, const struct verdict *v)
{
	size_t n = 0;

	for (size_t i = 0; i < verdict_get_count(v); i++) {
		const struct verdict_hit *h = verdict_get_hit(v, i);

		if (h->record < 0)
			continue;
		if (h->overrode != VERDICT_NONE)
			return false;
		n += h->kind == VERDICT_ACCEPTED;
	}
	return n == s->nsummed;
}

/* Every accepted hit's kept record into the fit's sums, in hit order. 0 or -EIO. */
static int add_accepted(struct run_save *s, const struct verdict *v)
{
	int rc;

	for (size_t i = 0; s->cfg->force_ch < 0 && s->keep && i < verdict_get_count(v); i++) {
		const struct verdict_hit *h = verdict_get_hit(v, i);

		if (h->kind != VERDICT_ACCEPTED || h->record < 0)
			continue;
		if ((rc = keep_decode(s->keep, h->record, s->recbuf)) < 0)
			return rc;
		fit_add_record(s->fit, s->recbuf);
	}
	return 0;
}

/* The modal fit, on a thread of its own while the rows are written. */
struct fit_job {
	struct run_save *s;
	const struct spec *sp;
	int rc;
	pthread_t thread;
	bool started, threaded;
};

static void *fit_main(void *arg)
{
	struct fit_job *j = arg;

	j->rc = fit_run(j->s->fit, j->sp, j->s->modes);
	return NULL;
}

/*
 * Start the modes' fit, from the H1 or from the accepted records (fit.h):
 * the sums are made good here (the records are read on this thread), the
 * fit itself runs on its own thread, or here when none can start. 0 or
 * -EIO; modes_finish must follow a 0.
 */
static int modes_start(struct run_save *s, const struct verdict *v, struct fit_job *j)
{
	int rc;

	*j = (struct fit_job){ .s = s, .sp = verdict_get_spec(v) };
	s->modes->nmodes = s->modes->nchart = 0;
	if (s->fit == NULL)
		return 0;
	if (!sums_current(s, v)) {	/* an override since, or a reprocessing: sum again */
		fit_reset(s->fit);
		if ((rc = add_accepted(s, v)) < 0)
			return rc;
	}
	j->started = true;
	j->threaded = thread_start(&j->thread, fit_main, j) == 0;
	if (!j->threaded)
		fit_main(j);
	return 0;
}

/* Wait for the fit. One that fails leaves the run without modes, said in the log: the run is kept. */
static void modes_finish(struct fit_job *j)
{
	if (!j->started)
		return;
	if (j->threaded)
		pthread_join(j->thread, NULL);
	j->started = false;
	if (j->rc < 0) {
		log_warn("the modal fit found no solution (%s): the run is stored without modes",
			 strerror(-j->rc));
		j->s->modes->nmodes = j->s->modes->nchart = 0;
	}
}

static int compute(struct run_save *s, const struct verdict *v)
{
	const struct spec *sp = verdict_get_spec(v);
	int rc;

	for (size_t i = 0; i < s->nch; i++) {
		s->ch[i].noise_floor = NAN;
		s->ch[i].npeaks = 0;
		if (spec_get_count(sp) == 0)
			continue;
		if (spec_get_noise_floor(sp, i, 0, s->floor_) == 0)
			s->ch[i].noise_floor = s->floor_[0];
		if ((rc = compute_channel(s, sp, i)) < 0)
			return rc;
	}
	s->npred = wheel_predict(&s->cfg->wheel, s->pred, SAVE_MAX_PREDICTIONS);
	if (cfg_format(s->cfg, s->cfgtext, SAVE_CFG_TEXT) < 0)
		return -ENOSPC;
	return 0;
}

/* ---- 2. write ----------------------------------------------------------- */

static void copy(char *dst, size_t len, const char *src)
{
	snprintf(dst, len, "%s", src ? src : "");
}

static void fill_run(const struct run_save *s, const struct spec *sp, const struct run_save_meta *m,
		     struct store_run *sr)
{
	const struct cfg *c = s->cfg;

	memset(sr, 0, sizeof(*sr));
	copy(sr->wheel, sizeof(sr->wheel), m->wheel);
	copy(sr->operator_, sizeof(sr->operator_), m->operator_);
	copy(sr->notes, sizeof(sr->notes), m->notes);
	copy(sr->recording, sizeof(sr->recording), m->recording);
	copy(sr->source, sizeof(sr->source), m->source);
	copy(sr->source_sha256, sizeof(sr->source_sha256), m->source_sha256);
	copy(sr->started_at, sizeof(sr->started_at), m->started_at);
	if (m->stand)
		copy(sr->stand, sizeof(sr->stand), m->stand);
	else if (c->store.stand[0])
		copy(sr->stand, sizeof(sr->stand), c->store.stand);
	else if (gethostname(sr->stand, sizeof(sr->stand)) != 0)
		sr->stand[0] = '\0';
	sr->stand[sizeof(sr->stand) - 1] = '\0';
	sr->parent_id = m->parent_id;
	sr->sample_rate = m->sample_rate;
	sr->block = (int64_t)s->block;
	sr->frames = (int64_t)m->frames;
	copy(sr->window, sizeof(sr->window), cfg_window_name(c->an.window));
	sr->exp_decay = spec_get_decay_rate(sp);
	sr->force_window = c->force_ch >= 0 ? c->an.force_window : 0;
	sr->averages_target = c->an.averages;
	sr->config = s->cfgtext;
	snprintf(sr->program_version, sizeof(sr->program_version), "impactd %s (%s)", version_number,
		 version_rev);
}

static int write_hits(struct run_save *s, struct store *st, int64_t id, const struct verdict *v)
{
	const void *blob;
	size_t len;
	int rc;

	for (size_t i = 0; i < verdict_get_count(v); i++) {
		const struct verdict_hit *h = verdict_get_hit(v, i);
		struct store_hit sh = {
			.index = (int)i + 1, .sample_index = h->frame, .time_s = h->time_s,
			.accepted = h->kind == VERDICT_ACCEPTED,
			.reason = h->kind == VERDICT_ACCEPTED ? NULL : verdict_name(h->kind),
			.double_hit_ratio = h->ratio, .second_hit_ms = h->second_ms,
			.double_hit_score = h->score, .nch = s->nch,
			.peak = h->has_peak ? h->peak : NULL, .overrode = verdict_name(h->overrode),
		};

		if ((rc = store_add_hit(st, id, &sh)) < 0)
			return rc;
		if (h->record < 0)
			continue;
		if ((rc = keep_get(s->keep, h->record, &blob, &len)) < 0 ||
		    (rc = store_add_record(st, id, sh.index, h->start, blob, len)) < 0)
			return rc;
	}
	return 0;
}

static int write_channel_results(struct run_save *s, struct store *st, int64_t id,
				 const struct spec *sp, size_t i)
{
	const struct chan *ch = &s->ch[i];
	const char *name = s->cfg->ch[i].name;
	double df = spec_get_df(sp);
	int rc;

	for (int k = 0; k < ch->nrows; k++) {
		const struct row *r = &ch->rows[k];

		if ((rc = store_add_spectrum(st, id, name, r->q->name, r->q->unit, s->nb, df, r->mag,
					     r->phase, r->q->is_complex ? ch->coh : NULL)) < 0)
			return rc;
	}
	for (int k = 0; k < ch->npeaks; k++) {
		const struct peaks_item *it = &ch->items[k];
		struct store_peak p = {
			.channel = name, .antiresonance = it->kind == PEAKS_ANTI,
			.frequency_hz = it->frequency, .level_db = it->level_db,
			.damping_ratio = it->damping, .coherence = ch->coh ? ch->coh[it->bin] : NAN,
			.prominence_db = it->prominence_db,
		};

		if ((rc = store_add_peak(st, id, &p)) < 0)
			return rc;
	}
	return 0;
}

/* The modes with their shapes, each channel's fit, and the chart. */
static int write_modes(const struct run_save *s, struct store *st, int64_t id)
{
	const struct fit_result *r = s->modes;
	int rc;

	for (size_t i = 0; i < r->nmodes; i++) {
		const struct fit_mode *fm = &r->modes[i];
		struct store_fit_mode m = {
			.n = (int)i + 1, .frequency_hz = fm->freq_hz, .damping_ratio = fm->zeta,
			.stable_orders = fm->stable, .mpc = fm->mpc, .nshape = r->nch,
		};

		copy(m.source, sizeof(m.source), r->source == FIT_H1 ? "h1" : "spectra");
		for (size_t o = 0; o < r->nch; o++) {
			copy(m.shape[o].channel, sizeof(m.shape[o].channel), s->cfg->ch[r->ch[o]].name);
			m.shape[o].magnitude = cabs(fm->shape[o]);
			m.shape[o].phase_deg = carg(fm->shape[o]) * 180.0 / M_PI;
		}
		if ((rc = store_add_mode(st, id, &m)) < 0)
			return rc;
	}
	for (size_t o = 0; r->nmodes > 0 && o < r->nch; o++)
		if ((rc = store_add_mode_fit(st, id, s->cfg->ch[r->ch[o]].name, r->fit[o])) < 0)
			return rc;
	for (size_t i = 0; i < r->nchart; i++) {
		const struct modal_pole *p = &r->chart[i];
		struct store_pole sp = { .order = p->order, .frequency_hz = p->freq_hz,
					 .damping_ratio = p->zeta };

		copy(sp.status, sizeof(sp.status), modal_status_name(p->status));
		if ((rc = store_add_pole(st, id, &sp)) < 0)
			return rc;
	}
	return 0;
}

static int write_rows(struct run_save *s, struct store *st, int64_t id, const struct verdict *v,
		      const struct run_save_meta *m)
{
	const struct cfg *c = s->cfg;
	const struct spec *sp = verdict_get_spec(v);
	int rc;

	for (size_t i = 0; i < s->nch; i++) {
		struct store_channel sc = {
			.position = (int)i, .file_index = c->ch[i].index,
			.force = c->ch[i].kind == CFG_CHAN_FORCE, .sensitivity = c->ch[i].sensitivity,
			.noise_floor = s->ch[i].noise_floor,
		};

		copy(sc.name, sizeof(sc.name), c->ch[i].name);
		if ((rc = store_add_channel(st, id, &sc)) < 0)
			return rc;
	}
	if ((rc = write_hits(s, st, id, v)) < 0)
		return rc;
	for (size_t i = 0; i < m->ngaps; i++)
		if ((rc = store_add_gap(st, id, (int)i + 1, (int64_t)m->gaps[i].pos, m->gaps[i].kind)) < 0)
			return rc;
	for (size_t i = 0; spec_get_count(sp) > 0 && i < s->nch; i++)
		if ((rc = write_channel_results(s, st, id, sp, i)) < 0)
			return rc;
	for (int i = 0; i < s->npred; i++) {
		const struct wheel_mode *w = &s->pred[i];
		struct store_prediction p = {
			.axial = w->axial, .n = w->n, .hub = w->hub, .torsion = w->torsion,
			.frequency_hz = w->frequency,
		};

		if ((rc = store_add_prediction(st, id, &p)) < 0)
			return rc;
	}
	return 0;
}

int run_save_write(struct run_save *s, struct store *st, const struct verdict *v,
		   const struct run_save_meta *m, int64_t *run_id)
{
	const struct spec *sp = verdict_get_spec(v);
	struct store_run sr;
	struct fit_job fit;
	int rc;

	if ((s->keep && (rc = keep_flush(s->keep)) < 0) || (rc = compute(s, v)) < 0 ||
	    (rc = modes_start(s, v, &fit)) < 0)
		return rc;
	fill_run(s, sp, m, &sr);
	if (m->lock)
		pthread_mutex_lock(m->lock);
	if ((rc = store_begin_run(st, &sr)) == 0) {
		rc = write_rows(s, st, sr.id, v, m);
		modes_finish(&fit);
		if (rc < 0 || (rc = write_modes(s, st, sr.id)) < 0)
			store_abort_run(st);
		else
			rc = store_commit_run(st, sr.id, verdict_get_accepted(v), verdict_get_rejected(v));
	}
	modes_finish(&fit);	/* a no-op but when the run could not begin */
	if (m->lock)
		pthread_mutex_unlock(m->lock);
	if (rc < 0)
		return rc;
	*run_id = sr.id;
	return 0;
}

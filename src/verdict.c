/*
 * verdict.c - each hit's verdict and the averages that follow (see verdict.h).
 */
#include "verdict.h"
#include "vec.h"
#include "detect.h"
#include "qc.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *const names[VERDICT_COUNT] = {
	[VERDICT_ACCEPTED] = "accepted",	[VERDICT_DOUBLE_HIT] = "double_hit",
	[VERDICT_OVERLOAD] = "overload",	[VERDICT_TRUNCATED] = "truncated",
	[VERDICT_NOT_USED] = "not_used",	[VERDICT_DATA_GAP] = "data_gap",
	[VERDICT_OPERATOR] = "operator",	[VERDICT_CONVERSION_CHANGED] = "conversion_changed",
};

struct verdict {
	struct verdict_params p;
	size_t nch, block;
	struct spec *spec;
	double *qc_work;		/* [qc_second_work_size(block, nch, rate)]; NULL with a force channel */
	struct verdict_hit *hits;
	size_t n, cap;
	int accepted, rejected;
	float *last;			/* with overrides: the last complete record [nch * block] */
	float *scratch;			/* with overrides: a record read back [nch * block] */
};

const char *verdict_name(enum verdict_kind k)
{
	return k >= 0 && k < VERDICT_COUNT ? names[k] : NULL;
}

enum verdict_kind verdict_parse(const char *s)
{
	for (int k = 0; s && k < VERDICT_COUNT; k++)
		if (strcmp(s, names[k]) == 0)
			return (enum verdict_kind)k;
	return VERDICT_NONE;
}

void verdict_params_init(struct verdict_params *p, const struct cfg *c, bool overrides)
{
	memset(p, 0, sizeof(*p));
	p->spec = (struct spec_params){
		.nfft = c->an.block, .rate = c->acq.sample_rate, .nch = c->nch,
		.force_ch = c->force_ch, .pre = (size_t)llround(c->trig.pretrigger * c->acq.sample_rate),
		.window = c->an.window == CFG_WIN_EXP ? SPEC_WIN_EXP : SPEC_WIN_RECT,
		.exp_end = c->an.exp_end, .force_window = c->force_ch >= 0 ? c->an.force_window : 0,
	};
	p->trig_ch = c->trig.ch;
	for (size_t i = 0; i < c->nch; i++) {	/* PCM full scale, or range_v of a float file */
		p->full_scale[i] = c->acq.range_v * cfg_channel_units_per_volt(&c->ch[i]);
		p->name[i] = c->ch[i].name;
	}
	p->target = c->an.averages;
	p->overrides = overrides;
}

int verdict_create(struct verdict **out, const struct verdict_params *p)
{
	struct verdict *v;
	size_t rec, work;
	int rc;

	if (p->spec.nch == 0 || p->spec.nch > CFG_MAX_CHANNELS || p->trig_ch < 0 ||
	    (size_t)p->trig_ch >= p->spec.nch || p->target < 0)
		return -EINVAL;
	if ((v = calloc(1, sizeof(*v))) == NULL)
		return -ENOMEM;
	v->p = *p;
	v->nch = p->spec.nch;
	v->block = p->spec.nfft;
	rec = v->nch * v->block;
	if ((rc = spec_create(&v->spec, &p->spec)) < 0)
		goto fail;
	rc = -ENOMEM;
	v->cap = 1024;
	/* the responses-only test's scratch: not needed when a force channel decides */
	work = p->spec.force_ch >= 0 ? 0 : qc_second_work_size(v->block, v->nch, p->spec.rate);
	if ((v->hits = malloc(sizeof(*v->hits) * v->cap)) == NULL ||
	    (work && (v->qc_work = malloc(sizeof(double) * work)) == NULL) ||
	    (p->overrides && (v->last = malloc(sizeof(float) * rec)) == NULL) ||
	    (p->overrides && (v->scratch = malloc(sizeof(float) * rec)) == NULL))
		goto fail;
	/*
	 * Fault the per-hit buffers in now, not at the first hit (it took 4 ms
	 * more). Both are written before they are read. The fill is not zero:
	 * the compiler turns malloc and a zero memset into calloc, whose pages
	 * stay unmapped until the first hit writes them.
	 */
	if (work)
		memset(v->qc_work, 0xa5, sizeof(double) * work);
	if (v->last)
		memset(v->last, 0xa5, sizeof(float) * rec);
	*out = v;
	return 0;
fail:
	verdict_destroy(v);
	return rc;
}

void verdict_destroy(struct verdict *v)
{
	if (v == NULL)
		return;
	spec_destroy(v->spec);
	free(v->qc_work);
	free(v->hits);
	free(v->last);
	free(v->scratch);
	free(v);
}

/* The verdict of one complete record [nch][block]. */
static enum verdict_kind judge(struct verdict *v, const float *rec, struct verdict_hit *h)
{
	const struct spec_params *sp = &v->p.spec;
	const float *x[CFG_MAX_CHANNELS];
	struct qc_second q;
	bool overload = false;
	int rc;

	for (size_t ch = 0; ch < v->nch; ch++) {
		float m;

		if (qc_overload(rec + ch * v->block, v->block, v->p.full_scale[ch], &m))
			overload = true;
		h->peak[ch] = m;
	}
	h->has_peak = true;
	if (overload)
		return VERDICT_OVERLOAD;
	if (sp->force_ch >= 0) {
		rc = qc_second_force(rec + (size_t)sp->force_ch * v->block, v->block, sp->pre, sp->rate,
				     &q);
	} else {	/* no force: every response channel, jointly */
		for (size_t ch = 0; ch < v->nch; ch++)
			x[ch] = rec + ch * v->block;
		rc = qc_second_impact(x, v->nch, v->block, sp->pre, sp->rate, v->qc_work, &q);
	}
	if (rc < 0)
		return VERDICT_ACCEPTED;	/* a record too short to search: nothing found */
	h->ratio = q.ratio;
	h->second_ms = q.delay_s * 1e3;
	h->score = q.score;
	return q.found ? VERDICT_DOUBLE_HIT : VERDICT_ACCEPTED;
}

int verdict_add(struct verdict *v, const struct detect_hit *dh, enum verdict_kind fixed,
		enum verdict_kind overrode, long record)
{
	struct verdict_hit *h;

	/* rare: doubles a few times per run */
	if (vec_grow(&v->hits, &v->cap, v->n, sizeof(*v->hits), 1024) < 0)
		return -ENOMEM;
	h = &v->hits[v->n++];
	memset(h, 0, sizeof(*h));
	h->frame = (int64_t)dh->trigger_frame;
	h->time_s = dh->time_s;
	h->start = dh->start_frame;
	h->ratio = NAN;
	h->second_ms = NAN;
	h->score = NAN;
	h->overrode = overrode;
	h->record = record;
	if (dh->truncated)
		h->kind = VERDICT_TRUNCATED;
	else if (fixed != VERDICT_NONE)
		h->kind = fixed;	/* across a gap, or an operator's verdict kept */
	else
		h->kind = judge(v, dh->data, h);
	if (h->kind == VERDICT_ACCEPTED && verdict_at_target(v))
		h->kind = VERDICT_NOT_USED;	/* the run had reached its target */
	if (h->kind == VERDICT_ACCEPTED) {
		if (v->last)
			spec_mark(v->spec);	/* a reject of this hit restores this */
		spec_add(v->spec, dh->data);
		v->accepted++;
	} else {
		v->rejected++;
	}
	if (v->last && !dh->truncated)	/* an accept of this hit adds this */
		memcpy(v->last, dh->data, sizeof(float) * v->nch * v->block);
	return (int)v->n;
}

/* Can hit idx (h) take this override? 0, or a negative errno with msg saying why not. */
static int may_override(const struct verdict *v, const struct verdict_hit *h, int idx, bool accept,
			char *msg, size_t len)
{
	if (accept == (h->kind == VERDICT_ACCEPTED)) {
		if (accept)
			snprintf(msg, len, "hit %d is already accepted", idx);
		else
			snprintf(msg, len, "hit %d is already rejected (%s)", idx, names[h->kind]);
		return -EALREADY;
	}
	if (!accept)
		return 0;
	if (h->kind == VERDICT_TRUNCATED || h->kind == VERDICT_DATA_GAP) {
		snprintf(msg, len, "hit %d is %s: its record is not one hit's data", idx, names[h->kind]);
		return -EINVAL;
	}
	if (h->kind == VERDICT_OVERLOAD) {	/* name the channel nearest its full scale */
		size_t top = 0;

		for (size_t c = 1; c < v->nch; c++)
			if (h->peak[c] / v->p.full_scale[c] > h->peak[top] / v->p.full_scale[top])
				top = c;
		snprintf(msg, len, "hit %d is clipped: %s at %.1f %% of full scale (a clipped record "
			 "distorts its whole spectrum): not accepted", idx,
			 v->p.name[top] ? v->p.name[top] : "a channel", 100 * h->peak[top] / v->p.full_scale[top]);
		return -EINVAL;
	}
	if (h->kind == VERDICT_CONVERSION_CHANGED) {
		snprintf(msg, len, "hit %d came after the device's conversion changed: "
			 "the session's recording cannot reproduce it", idx);
		return -EINVAL;
	}
	if (h->kind == VERDICT_NOT_USED) {
		snprintf(msg, len, "hit %d came after the target was reached", idx);
		return -EINVAL;
	}
	return 0;
}

/* Set h's verdict and the counts; the averages are the caller's. */
static void flip(struct verdict *v, struct verdict_hit *h, bool accept)
{
	if (accept) {
		/* accepting an operator's reject undoes it: the automatic verdict again */
		h->overrode = h->overrode != VERDICT_NONE ? VERDICT_NONE : h->kind;
		h->kind = VERDICT_ACCEPTED;
		v->accepted++;
		v->rejected--;
	} else {
		h->kind = h->overrode != VERDICT_NONE ? h->overrode : VERDICT_OPERATOR;
		h->overrode = h->overrode != VERDICT_NONE ? VERDICT_NONE : VERDICT_ACCEPTED;
		v->accepted--;
		v->rejected++;
	}
}

int verdict_override(struct verdict *v, bool accept, char *msg, size_t len)
{
	struct verdict_hit *h;
	int idx = (int)v->n, rc;

	if (v->last == NULL) {
		snprintf(msg, len, "this run takes no override");
		return -ENOTSUP;
	}
	if (v->n == 0) {
		snprintf(msg, len, "no hit yet in this session");
		return -ENOENT;
	}
	h = &v->hits[v->n - 1];
	if ((rc = may_override(v, h, idx, accept, msg, len)) < 0)
		return rc;
	if (accept) {
		spec_mark(v->spec);
		spec_add(v->spec, v->last);
	} else if (spec_undo(v->spec) < 0) {	/* cannot happen: the last accept marked */
		snprintf(msg, len, "hit %d: its spectra cannot be taken back", idx);
		return -EIO;
	}
	flip(v, h, accept);
	snprintf(msg, len, "hit %d %s", idx, accept ? "accepted" : "rejected");
	return idx;
}

/*
 * The averages again from nothing: every accepted hit's record, in hit
 * order, the sums marked before the last hit's (as verdict_add leaves
 * them). 0, or get's error.
 */
static int rebuild(struct verdict *v, verdict_record_fn get, void *arg)
{
	spec_reset(v->spec);
	for (size_t i = 0; i < v->n; i++) {
		const struct verdict_hit *h = &v->hits[i];
		int rc;

		if (h->kind != VERDICT_ACCEPTED)
			continue;
		if ((rc = get(arg, h->record, v->scratch)) < 0)
			return rc;
		if (i == v->n - 1)
			spec_mark(v->spec);
		spec_add(v->spec, v->scratch);
	}
	return 0;
}

int verdict_override_hit(struct verdict *v, int idx, bool accept, verdict_record_fn get, void *arg,
			 char *msg, size_t len)
{
	struct verdict_hit *h, saved;
	int rc, accepted = v->accepted, rejected = v->rejected;

	if (v->last == NULL || idx == (int)v->n)	/* the last hit: exactly, without records */
		return verdict_override(v, accept, msg, len);
	if (idx < 1 || (size_t)idx > v->n) {
		snprintf(msg, len, "no hit %d in this session (it has %zu)", idx, v->n);
		return -ENOENT;
	}
	h = &v->hits[idx - 1];
	if ((rc = may_override(v, h, idx, accept, msg, len)) < 0)
		return rc;
	for (size_t i = 0; i < v->n; i++)	/* the averages are rebuilt from the records */
		if ((v->hits[i].kind == VERDICT_ACCEPTED || (int)i == idx - 1) && v->hits[i].record < 0) {
			snprintf(msg, len, "hit %zu's record is not kept ([store] keep_records = off): "
				 "only the last hit can be overridden", i + 1);
			return -ENOTSUP;
		}
	saved = *h;
	flip(v, h, accept);
	if ((rc = rebuild(v, get, arg)) < 0) {
		*h = saved;
		v->accepted = accepted;
		v->rejected = rejected;
		snprintf(msg, len, "hit %d: its record could not be read back (%s)%s", idx, strerror(-rc),
			 rebuild(v, get, arg) < 0 ? "; the averages may be wrong" : "");
		return rc;
	}
	snprintf(msg, len, "hit %d %s", idx, accept ? "accepted" : "rejected");
	return idx;
}

size_t verdict_get_count(const struct verdict *v)
{
	return v->n;
}

const struct verdict_hit *verdict_get_hit(const struct verdict *v, size_t i)
{
	return i < v->n ? &v->hits[i] : NULL;
}

int verdict_get_accepted(const struct verdict *v)
{
	return v->accepted;
}

int verdict_get_rejected(const struct verdict *v)
{
	return v->rejected;
}

bool verdict_at_target(const struct verdict *v)
{
	return v->p.target > 0 && v->accepted >= v->p.target;
}

const struct spec *verdict_get_spec(const struct verdict *v)
{
	return v->spec;
}

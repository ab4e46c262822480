/*
 * qc.c - quality checks of one impact record (see qc.h).
 */
#include "qc.h"
#include "lpc.h"
#include "qcsub.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

_Static_assert(QCSUB_ORDER <= LPC_MAX_ORDER, "the subspace test's predictor fits lpc's");

bool qc_overload(const float *x, size_t n, double full_scale, float *peak)
{
	float hi = -INFINITY, lo = INFINITY;
	size_t run_hi = 0, run_lo = 0, best_hi = 0, best_lo = 0;
	bool flat_hi, flat_lo;

	for (size_t k = 0; k < n; k++) {
		hi = x[k] > hi ? x[k] : hi;
		lo = x[k] < lo ? x[k] : lo;
	}
	*peak = fabsf(hi) > fabsf(lo) ? fabsf(hi) : fabsf(lo);
	if (*peak >= QC_OVERLOAD_FRACTION * full_scale)
		return true;
	flat_hi = fabsf(hi) >= 0.25 * full_scale;
	flat_lo = fabsf(lo) >= 0.25 * full_scale;
	if (!flat_hi && !flat_lo)
		return false;		/* too small to be clipped: no second pass */
	/* runs of samples equal to the record's extremes */
	for (size_t k = 0; k < n; k++) {
		run_hi = x[k] == hi ? run_hi + 1 : 0;
		run_lo = x[k] == lo ? run_lo + 1 : 0;
		if (run_hi > best_hi)
			best_hi = run_hi;
		if (run_lo > best_lo)
			best_lo = run_lo;
	}
	return (flat_hi && best_hi >= QC_FLAT_RUN) || (flat_lo && best_lo >= QC_FLAT_RUN);
}

int qc_second_force(const float *f, size_t n, size_t trig, double fs, struct qc_second *out)
{
	size_t win = (size_t)(0.010 * fs), p = trig, start, end, guard, p2 = 0;
	double peak = 0, second = 0;

	*out = (struct qc_second){ .ratio = 0, .delay_s = NAN, .shape = NAN, .z = NAN,
				   .contact_s = 0, .score = 0, .found = false };
	if (trig >= n)
		return -EINVAL;
	for (size_t k = trig; k < n && k <= trig + win; k++)
		if (fabs(f[k]) > peak) {
			peak = fabs(f[k]);
			p = k;
		}
	if (peak <= 0)
		return 0;
	for (start = p; start > 0 && fabs(f[start - 1]) >= QC_FORCE_EDGE * peak; start--)
		;
	for (end = p; end < n && fabs(f[end]) >= QC_FORCE_EDGE * peak; end++)
		;
	/* the contact: where |f| stays above the edge; a second one from one contact later */
	guard = end - start;
	out->contact_s = (double)guard / fs;
	for (size_t k = end + guard; k < n; k++)
		if (fabs(f[k]) > second) {
			second = fabs(f[k]);
			p2 = k;
		}
	out->ratio = second / peak;
	if (p2 > 0)
		out->delay_s = (double)(p2 - p) / fs;
	out->score = out->ratio / QC_FORCE_RATIO;
	out->found = out->ratio > QC_FORCE_RATIO;
	return 0;
}



/* ---- a second impact, from the responses alone ---------------------------- */

/* One response channel's whitened record. */
struct wchan {
	float *e;			/* prediction error [n] */
	double *cum;			/* its prefix energy [n + 1] */
	double e1;			/* the template's energy */
	double noise;			/* e's noise variance per sample (robust) */
	double a[QCSUB_ORDER + 1];	/* its predictor */
	size_t p;			/* of order p */
	float *tv, *ti;			/* the template's samples and their offsets [nt] */
	size_t nt;
};

/* The halvings before the subspace test: to QCSUB_DECIMATE_HZ or less, at most QCSUB_DECIMATE_MAX. */
static size_t decimation(double fs)
{
	size_t D = 1;

	while (fs / (double)D > QCSUB_DECIMATE_HZ && D < QCSUB_DECIMATE_MAX)
		D *= 2;
	return D;
}

/* The subspace test's prefix energy, in doubles: its record's, or the half-band's scratch. */
static size_t long_cum(size_t n, size_t D)
{
	return D == 1 ? n + 1 : (n / D > n / 4 ? n / D : n / 4) + 1;
}

/*
 * Doubles of work per channel: e as floats, cum, the template as floats;
 * then the subspace test's halvings and error (n floats), its cum, and
 * its scratch.
 */
static size_t chan_doubles(size_t n, double fs)
{
	return n / 2 + 1 + n + 1 + QC_TEMPLATE_MAX + n / 2 + 1 + long_cum(n, decimation(fs)) + QCSUB_WORK;
}

size_t qc_second_work_size(size_t n, size_t nch, double fs)
{
	return nch * chan_doubles(n, fs);
}

size_t qc_order(double fs)
{
	size_t p = (size_t)lround(QC_LPC_SPAN * fs);

	return p < 8 ? 8 : p > QC_LPC_ORDER ? QC_LPC_ORDER : p;
}

/*
 * The second stage's prediction gain on the first stage's error y (p2
 * frames before, m from there) under a2 [p2 + 1]: at least gain (e2:
 * scratch [m]).
 */
static bool gains(const float *y, size_t p2, size_t m, const double *a2, double gain, double *e2)
{
	double s1 = 0, s2 = 0;

	if (gain <= 0)
		return true;
	lpc_error_at(y, p2, m, a2, p2, e2);
	for (size_t k = 0; k < m; k++) {
		s1 += (double)y[p2 + k] * y[p2 + k];
		s2 += e2[k] * e2[k];
	}
	return s1 >= gain * s2;
}

/*
 * Whiten channel x [n] in two stages, as one predictor: p1 taps fitted on
 * QC_FIT_S of the free decay from `from`, then, when p2 > 0, p2 taps
 * fitted the same way on the first QC_FIT2_S of the first stage's error
 * (into scratch [p2 + QC_FIT2_S fs] floats), the two convolved (p1 + p2 <=
 * QCSUB_ORDER) when its prediction gain there is gain or more (0: always);
 * both fits leave out the error's bursts beyond `burst` deviations
 * (lpc_fit; INFINITY: none). The error in w. The second stage takes up
 * what a mode damped at 3 to 5 %, gone a few ms into the fit, left in the
 * first one's error. 0, or -EDOM when the first stage cannot be fitted.
 */
static int whiten(const float *x, size_t n, size_t from, double fs, size_t p1, size_t p2,
		  double gain, double burst, float *scratch, struct wchan *w)
{
	size_t m = (size_t)(QC_FIT2_S * fs);
	double a1[QCSUB_ORDER + 1], a2[QCSUB_ORDER + 1];

	/* cum is the fits' scratch, e their bytes: both written last */
	if (lpc_fit(x, n, from, (size_t)(QC_FIT_S * fs), p1, burst, a1, w->cum, n + 1,
		    (unsigned char *)w->e) < 0)
		return -EDOM;
	memcpy(w->a, a1, sizeof(double) * (p1 + 1));
	w->p = p1;
	if (m > n - from)
		m = n - from;
	if (p2 > 0 && p2 <= from) {
		lpc_error_at(x, from - p2, p2 + m, a1, p1, w->cum);	/* the first stage's error */
		for (size_t k = 0; k < p2 + m; k++)
			scratch[k] = (float)w->cum[k];
		if (lpc_fit(scratch, p2 + m, p2, m, p2, burst, a2, w->cum, n + 1,
			    (unsigned char *)w->e) == 0 && gains(scratch, p2, m, a2, gain, w->cum)) {
			for (size_t k = 0; k <= p1 + p2; k++) {
				double c = 0;

				for (size_t i = k > p2 ? k - p2 : 0; i <= k && i <= p1; i++)
					c += a1[i] * a2[k - i];
				w->a[k] = c;
			}
			w->p = p1 + p2;
		}
	}
	lpc_error(x, n, w->a, w->p, w->e, w->cum);
	return 0;
}

/* The spike test's second stage at fs [Hz]: QC_LPC2_SPAN of taps, none below QC_LPC2_MIN. */
static size_t stage2(double fs, size_t p1)
{
	size_t p2 = (size_t)lround(QC_LPC2_SPAN * fs);

	if (p2 < QC_LPC2_MIN)
		return 0;
	return p2 > QCSUB_ORDER - p1 ? QCSUB_ORDER - p1 : p2;
}

/* The sum over the channels of e[k]^2 over the channel's noise: each weighted by its SNR. */
static double joint(const struct wchan *w, size_t nch, size_t k)
{
	double s = 0;

	for (size_t c = 0; c < nch; c++)
		s += (double)w[c].e[k] * w[c].e[k] / w[c].noise;
	return s;
}

/*
 * The first spike, jointly: within 1 ms of trig, the first frame where the
 * sum over the channels of e^2 over their noise (joint) reaches
 * QC_FIRST of its largest, taken to its top; and its extent [*start, *end):
 * where that sum stays above QC_SPIKE_EDGE of the largest.
 */
static void first_spike(const struct wchan *w, size_t nch, size_t n, size_t trig, double fs,
			size_t *start, size_t *end)
{
	size_t near = (size_t)(0.001 * fs), lo = trig > near ? trig - near : 0;
	size_t hi = trig + near < n ? trig + near : n - 1, k1 = trig;
	double best = -1, thr;

	for (size_t k = lo; k <= hi; k++)
		if (joint(w, nch, k) > best)
			best = joint(w, nch, k);
	/* the first impact is the first spike near the largest, not the largest: a rebound can match it */
	for (k1 = lo; k1 < hi && joint(w, nch, k1) < QC_FIRST * best; k1++)
		;
	while (k1 < hi && joint(w, nch, k1 + 1) > joint(w, nch, k1))	/* to its top */
		k1++;
	thr = QC_SPIKE_EDGE * best;
	for (*start = k1; *start > lo && joint(w, nch, *start - 1) >= thr; (*start)--)
		;
	for (*end = k1 + 1; *end < n && joint(w, nch, *end) >= thr; (*end)++)
		;
}

/* The error's energy in the window of L frames from k. */
static double energy(const double *cum, size_t k, size_t L)
{
	return cum[k + L] - cum[k];
}

/*
 * The error around a window of L frames from k, per channel: its mean e^2
 * over bg frames just before the window or just after it, the quieter
 * side (the side towards the first impact holds its tail).
 */
static double local_level(const struct wchan *w, size_t k, size_t L, size_t bg, size_t n)
{
	double before = k >= bg ? energy(w->cum, k - bg, bg) / (double)bg : INFINITY;
	double after = k + L + bg <= n ? energy(w->cum, k + L, bg) / (double)bg : INFINITY;
	double m = before < after ? before : after;

	/* never below the noise floor: a quiet stretch by chance must not inflate z */
	return isfinite(m) && m > w->noise ? m : w->noise;
}

/*
 * The first impact's template in channel w: its error over L frames from
 * start, the samples within QC_TEMPLATE_NOISE noise deviations zeroed.
 * Returns its energy.
 */
static double make_template(struct wchan *w, size_t start, size_t L)
{
	double thr2 = QC_TEMPLATE_NOISE * QC_TEMPLATE_NOISE * w->noise;

	w->nt = 0;
	w->e1 = 0;
	for (size_t j = 0; j < L; j++) {
		double v = w->e[start + j];

		if (v * v > thr2) {
			w->tv[w->nt] = (float)v;
			w->ti[w->nt++] = (float)j;
			w->e1 += v * v;
		}
	}
	return w->e1;
}

/*
 * The joint statistics at lag: each channel weighted by its template's
 * energy over its noise (a matched filter over all channels at once).
 */
static struct qcsub_cand at_lag(const struct wchan *w, size_t nch, size_t start, size_t lag, size_t L,
			  size_t bg, size_t n)
{
	double C = 0, E = 0, Wn = 0, V = 0;

	for (size_t c = 0; c < nch; c++) {
		const float *y = w[c].e + start + lag;
		double acc = 0, wt = 1.0 / w[c].noise;

		if (w[c].nt == 0)	/* left out: its first spike is all noise */
			continue;
		for (size_t j = 0; j < w[c].nt; j++)
			acc += w[c].tv[j] * y[(size_t)w[c].ti[j]];
		C += wt * acc;
		E += wt * w[c].e1;
		Wn += wt * energy(w[c].cum, start + lag, L);
		V += wt * wt * local_level(&w[c], start + lag, L, bg, n) * w[c].e1;
	}
	return (struct qcsub_cand){ .q = C / E, .shape = C / sqrt(E * Wn + 1e-300), .z = C / sqrt(V + 1e-300),
			      .lag = (long)lag };
}

/* What one test found: its pass, its best, and its bound when no lag was a candidate. */
struct found {
	struct qcsub_cand lim;	/* the test's limits */
	struct qcsub_cand pass, any;
	double bound;		/* the largest Cauchy-Schwarz bound on the ratio */
	double snr;		/* the template's energy over the noise, summed over the channels */
};

/*
 * The spike test's first lag: QC_MIN_DELAY after the first spike's onset,
 * less QC_LAG_SLACK frames for where within a frame each contact began,
 * and never inside the template (L frames).
 */
static size_t first_lag(size_t L, double fs)
{
	size_t lag = (size_t)ceil(QC_MIN_DELAY * fs) - QC_LAG_SLACK;

	return lag > L ? lag : L;
}

/*
 * The spike test: the short predictor's error correlated with the first
 * spike's, lags from about 1 ms. Fills f; 0, or 1 when there is nothing
 * to test (the record too short, no template in any channel).
 */
static int spike_test(struct wchan *w, size_t nch, size_t n, size_t start, double fs, struct found *f)
{
	size_t L = (size_t)ceil(QC_MIN_DELAY * fs) - QC_ONSET_SLACK, bg = (size_t)(QC_LOCAL_S * fs), t1;
	double E = 0, most = 0, inv[QC_MAX_RESPONSES];

	/*
	 * The template covers the first impact's error over L frames, 1 ms
	 * from its onset (less the onset's slack): a soft tip's end, a second
	 * edge in the error, lies inside. Lags from L on: no overlap.
	 */
	if (L > QC_TEMPLATE_MAX || start + 2 * L >= n)
		return 1;
	for (size_t c = 0; c < nch; c++)
		if (!((w[c].noise = lpc_noise(w[c].e, start + L, n)) > 0))
			return 1;
	t1 = n - L - start;
	for (size_t c = 0; c < nch; c++) {	/* a channel whose first spike is all noise: left out */
		inv[c] = make_template(&w[c], start, L) > 0 ? 1.0 / w[c].noise : 0;
		E += w[c].e1 * inv[c];
	}
	if (!(E > 0))
		return 1;
	for (size_t lag = first_lag(L, fs); lag < t1; lag++) {
		double bound = 0;
		struct qcsub_cand cd;

		/* Cauchy-Schwarz: |q| <= sqrt(window / template), weighted; skip what cannot pass */
		for (size_t c = 0; c < nch; c++)
			bound += energy(w[c].cum, start + lag, L) * inv[c];
		if (bound > most)
			most = bound;
		if (bound <= QC_RATIO * QC_RATIO * E)
			continue;
		cd = at_lag(w, nch, start, lag, L, bg, n);
		if (cd.q > f->any.q)
			f->any = cd;
		if (cd.q > f->lim.q && cd.shape > f->lim.shape && cd.z > f->lim.z && cd.q > f->pass.q)
			f->pass = cd;
	}
	f->bound = sqrt(most / E);
	f->snr = E;
	return 0;
}

/*
 * The channels the spike test kept, brought down to the subspace test's
 * rate into their second half of the work: g[i].e and g[i].cum point into
 * it, xd[i] at the halved record (n / D frames). Returns how many.
 */
static size_t sub_decimate(const float *const *x, const struct wchan *w, size_t nch, size_t n,
			   double fs, double *work, struct wchan *g, const float **xd)
{
	size_t m = 0, per = chan_doubles(n, fs), half = n / 2 + 1 + n + 1 + QC_TEMPLATE_MAX;
	size_t D = decimation(fs);

	for (size_t c = 0; c < nch; c++) {
		double *base = work + c * per + half;
		size_t len = n;

		if (w[c].nt == 0)	/* left out by the spike test */
			continue;
		xd[m] = x[c];
		g[m].e = (float *)base;
		g[m].cum = base + n / 2 + 1;	/* [long_cum(n, D)] */
		/* each half-rate stage after the last in the error's room, then the error: n floats */
		for (size_t d = 1; d < D; d *= 2, len /= 2) {
			qcsub_decimate(xd[m], len, g[m].e, (float *)g[m].cum,
				       2 * d < D ? QCSUB_HALFBAND_EARLY : QCSUB_HALFBAND);
			xd[m] = g[m].e;
			g[m].e += len / 2;
		}
		m++;
	}
	return m;
}

/*
 * Whiten the m halved channels xd by the long predictor, its fit leaving
 * out the error's bursts or not (burst: lpc_fit's, INFINITY for none),
 * into ch; returns how many could be (a silent one is left out).
 */
static size_t sub_whiten(struct wchan *g, const float *const *xd, size_t m, size_t n, size_t from,
			 size_t t0, double fs, double burst, struct qcsub_chan *ch)
{
	size_t D = decimation(fs), k = 0;
	double fd = fs / (double)D;

	for (size_t i = 0; i < m; i++) {
		if (whiten(xd[i], n / D, from / D, fd, qcsub_order(fd), 0, 0, burst, NULL, &g[i]) < 0 ||
		    !((g[i].noise = lpc_noise(g[i].e, t0 / D + (size_t)(QCSUB_WIN_S * fs) / D, n / D)) > 0))
			continue;
		ch[k++] = (struct qcsub_chan){ .e = g[i].e, .cum = g[i].cum, .a = g[i].a, .p = g[i].p,
					       .noise = g[i].noise, .work = g[i].cum + long_cum(n, D) };
	}
	return k;
}

/*
 * The modal subspace test (qcsub.h) on the channels the spike test kept,
 * in two ranges of lags. Up to QCSUB_FAR_S the long predictor is fitted
 * on all of the decay: a mode damped at 3 to 5 % bursts out of the first
 * fit's error there, and a fit without it would leave it ringing, a jump
 * at every short lag. From QCSUB_FAR_S, where that mode is gone, the
 * fit leaves the bursts out (a rebound's own jump among them). The
 * second range is searched when the first passed nothing.
 */
static void modal_test(const float *const *x, const struct wchan *w, size_t nch, size_t n,
		       size_t from, size_t t0, double fs, double *work, struct found *f)
{
	struct wchan g[QC_MAX_RESPONSES];
	struct qcsub_chan ch[QC_MAX_RESPONSES];
	const float *xd[QC_MAX_RESPONSES];
	size_t D = decimation(fs), m = sub_decimate(x, w, nch, n, fs, work, g, xd), k;
	size_t far = (size_t)(QCSUB_FAR_S * fs) / D;
	struct found f2 = *f;

	k = sub_whiten(g, xd, m, n, from, t0, fs, INFINITY, ch);
	if (k > 0 && qcsub_search(ch, k, n / D, t0 / D, fs / (double)D, (size_t)(QCSUB_FROM_S * fs) / D,
				  far, &f->lim, &f->pass, &f->any, &f->bound) < 0)
		f->pass.lag = f->any.lag = -1;
	if (f->pass.lag < 0) {
		k = sub_whiten(g, xd, m, n, from, t0, fs, QCSUB_BURST, ch);
		if (k > 0 && qcsub_search(ch, k, n / D, t0 / D, fs / (double)D, far, n / D, &f2.lim,
					  &f2.pass, &f2.any, &f2.bound) == 0) {
			f->pass = f2.pass;
			if (f2.any.q > f->any.q)
				f->any = f2.any;
			f->bound = fmax(f->bound, f2.bound);
		}
	}
	f->pass.lag = f->pass.lag >= 0 ? f->pass.lag * (long)D : -1;	/* in the record's frames */
	f->any.lag = f->any.lag >= 0 ? f->any.lag * (long)D : -1;
}

/* A candidate's score: the least of its three statistics over their limits. */
static double score_of(const struct qcsub_cand *c, const struct qcsub_cand *lim)
{
	return fmin(fmin(c->q / lim->q, c->shape / lim->shape), c->z / lim->z);
}

/* What a test found, as qc_second: its pass, else its best lag, else its bound. */
static struct qc_second report(const struct found *f, double fs, double contact_s)
{
	const struct qcsub_cand *b = f->pass.lag >= 0 ? &f->pass : &f->any;

	if (b->lag < 0)	/* no window could reach QC_RATIO: the bound is what was decided on */
		return (struct qc_second){ .ratio = f->bound, .delay_s = NAN, .shape = NAN, .z = NAN,
					   .contact_s = contact_s, .score = f->bound / f->lim.q };
	return (struct qc_second){ .ratio = b->q, .delay_s = (double)b->lag / fs,
				   .shape = b->shape, .z = b->z, .contact_s = contact_s,
				   .found = b == &f->pass, .score = score_of(b, &f->lim) };
}

int qc_second_impact(const float *const *x, size_t nch, size_t n, size_t trig, double fs,
		     double *work, struct qc_second *out)
{
	struct wchan w[QC_MAX_RESPONSES];
	size_t guard = (size_t)(QC_FIT_FROM * fs), start, end, t0, per = chan_doubles(n, fs);
	size_t p1 = qc_order(fs), p2 = stage2(fs, p1);
	double gain = p2 < QC_LPC2_ALWAYS ? QC_LPC2_GAIN : 0;	/* a short second stage: where it pays */
	struct found sf = { { QC_RATIO, QC_SHAPE, QC_MIN_Z, 0 }, { 0, 0, 0, -1 }, { 0, 0, 0, -1 }, 0, 0 };
	struct found mf = { { QC_RATIO, QCSUB_SHAPE, QC_MIN_Z, 0 }, { 0, 0, 0, -1 }, { 0, 0, 0, -1 }, 0, 0 };
	struct qc_second ms;

	*out = (struct qc_second){ .ratio = 0, .delay_s = NAN, .shape = 0, .z = 0, .score = 0,
				   .found = false };
	if (nch == 0 || nch > QC_MAX_RESPONSES || n < trig + (size_t)(0.004 * fs) + 4 * QC_LPC_ORDER)
		return -EINVAL;
	for (size_t c = 0; c < nch; c++) {
		w[c].e = (float *)(work + c * per);
		w[c].cum = work + c * per + n / 2 + 1;
		w[c].tv = (float *)(w[c].cum + n + 1);
		w[c].ti = w[c].tv + QC_TEMPLATE_MAX;
		/* the scratch: the subspace test's room, not in use yet */
		if (whiten(x[c], n, trig + guard, fs, p1, p2, gain, QC_BURST,
			   (float *)(work + c * per + n / 2 + 1 + n + 1 + QC_TEMPLATE_MAX), &w[c]) < 0)
			return 0;	/* silence: nothing to find */
	}
	for (size_t c = 0; c < nch; c++)	/* each channel's weight in finding the first spike */
		if (!((w[c].noise = lpc_noise(w[c].e, trig + (size_t)(QC_MIN_DELAY * fs), n)) > 0))
			return 0;
	first_spike(w, nch, n, trig, fs, &start, &end);
	out->contact_s = (double)(end - start) / fs;
	if (spike_test(w, nch, n, start, fs, &sf))
		return 0;
	*out = report(&sf, fs, out->contact_s);
	if (out->found || QC_SUB_AMP * sqrt(sf.snr) >= QC_SUB_Z)
		return 0;	/* found, or a rebound would stand far out of the spike test's noise */
	t0 = start > QC_ONSET_SLACK ? start - QC_ONSET_SLACK : 0;
	modal_test(x, w, nch, n, trig + guard, t0, fs, work, &mf);
	ms = report(&mf, fs, out->contact_s);
	if (ms.found || ms.score > out->score)
		*out = ms;
	return 0;
}

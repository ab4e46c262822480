/*
 * qc.c - quality checks of one impact record (see qc.h).
 */
#include "qc.h"

#include <errno.h>
#include <math.h>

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

double qc_double_force(const float *f, size_t n, size_t trig, double fs)
{
	size_t win = (size_t)(0.010 * fs), guard = (size_t)(0.0005 * fs) + 1;
	size_t p = trig, end;
	double peak = 0, second = 0;

	for (size_t k = trig; k < n && k <= trig + win; k++)
		if (fabs(f[k]) > peak) {
			peak = fabs(f[k]);
			p = k;
		}
	if (peak <= 0)
		return 0;
	for (end = p; end < n && fabs(f[end]) >= 0.05 * peak; end++)
		;
	for (size_t k = end + guard; k < n; k++)
		if (fabs(f[k]) > second)
			second = fabs(f[k]);
	return second / peak;
}

size_t qc_lpc_work_size(size_t n)
{
	/* r, a; e and c as floats (n doubles' room); the error's prefix energy
	 * (n + 1); the correlation's (n + 1) */
	return 2 * (QC_LPC_ORDER + 1) + n + 2 * (n + 1);
}

int qc_levinson(const double *r, double *a, size_t order)
{
	double err = r[0], tmp[QC_LPC_ORDER + 1];

	if (!(r[0] > 0) || order > QC_LPC_ORDER)
		return -EDOM;
	a[0] = 1.0;
	for (size_t i = 1; i <= order; i++)
		a[i] = 0.0;
	for (size_t i = 1; i <= order; i++) {
		double acc = r[i], k;

		for (size_t j = 1; j < i; j++)
			acc += a[j] * r[i - j];
		k = -acc / err;
		for (size_t j = 0; j <= i; j++)
			tmp[j] = a[j];
		for (size_t j = 1; j < i; j++)
			a[j] = tmp[j] + k * tmp[i - j];
		a[i] = k;
		err *= 1.0 - k * k;
		if (!(err > 0))
			break;	/* perfectly predictable: keep what we have */
	}
	return 0;
}

/* The predictor of order p fitted to x[from, from + fit): autocorrelation r, coefficients a. */
static int fit_predictor(const float *x, size_t from, size_t fit, size_t p, double *r, double *a)
{
	for (size_t lag = 0; lag <= p; lag++) {
		double acc[4] = { 0, 0, 0, 0 };	/* four chains: no wait on each add */
		size_t k = from + lag;

		for (; k + 4 <= from + fit; k += 4)
			for (size_t u = 0; u < 4; u++)
				acc[u] += (double)x[k + u] * (double)x[k + u - lag];
		for (; k < from + fit; k++)
			acc[0] += (double)x[k] * (double)x[k - lag];
		r[lag] = (acc[0] + acc[1]) + (acc[2] + acc[3]);
	}
	r[0] *= 1.0 + 1e-9;	/* white-noise floor: keeps the recursion stable */
	return qc_levinson(r, a, p);
}

/* The prediction error e [n] of x under a, and its prefix energy cum [n + 1]. */
static void prediction_error(const float *restrict x, size_t n, const double *a, size_t p,
			     float *restrict e, double *restrict cum)
{
	float af[QC_LPC_ORDER + 1];

	/* loops ordered to vectorise */
	for (size_t j = 0; j <= p; j++)
		af[j] = (float)a[j];
	for (size_t k = 0; k < n; k++)
		e[k] = k < p ? 0 : x[k];
	for (size_t j = 1; j <= p; j++)
		for (size_t k = p; k < n; k++)
			e[k] += af[j] * x[k - j];
	/* prefix energy of the error: any window's energy in O(1) */
	cum[0] = 0;
	for (size_t k = 0; k < n; k++)
		cum[k + 1] = cum[k] + (double)e[k] * e[k];
}

/* The error's energy in the window of L frames from k. */
static double energy(const double *cum, size_t k, size_t L)
{
	return cum[k + L] - cum[k];
}

/*
 * The matched filter's statistic over positions from .. from + m - 1 (see
 * qc_double_lpc): the ratio of the best second spike, *z its jump in RMS.
 */
struct spike {
	const float *e;			/* the prediction error */
	float *c;			/* [m] scratch: the correlation */
	const double *cum;		/* the error's prefix energy */
	double *cc;			/* [m + 1] scratch: the correlation's */
	size_t L, k1, from, m;		/* window, first spike, search start and length */
	double e1;			/* the first spike's energy */
	double fs;
};

/* The first position from which a window could reach QC_LPC_RATIO, less 10 ms; m if none. */
static size_t search_start(const struct spike *s, double *bq)
{
	size_t W = (size_t)(0.010 * s->fs), k0 = s->m;
	double thr = QC_LPC_RATIO * QC_LPC_RATIO * s->e1;

	*bq = 0;
	for (size_t k = 0; k < s->m; k++) {
		double e = energy(s->cum, s->from + k, s->L), bound = sqrt(e / s->e1);

		if (bound > *bq)
			*bq = bound;
		if (e > thr && k0 == s->m)
			k0 = k > W ? k - W : 0;
	}
	return k0;
}

static double second_spike(struct spike *s, double *z)
{
	size_t W = (size_t)(0.010 * s->fs), G = (size_t)(0.0005 * s->fs) + 1, best = 0;
	size_t W_min = (size_t)(0.001 * s->fs) + 1, m = s->m, k0;
	float *c = s->c;
	double *cc = s->cc, bz = -1, bq, acc = 0;

	*z = 0;
	if ((k0 = search_start(s, &bq)) == m)	/* nothing can reach the ratio: bq bounds it */
		return bq;
	for (size_t k = k0; k < m; k++)
		c[k] = 0;
	for (size_t j = 0; j < s->L; j++) {
		float t = s->e[s->k1 + j];

		for (size_t k = k0; k < m; k++)
			c[k] += t * s->e[s->from + k + j];
	}
	bq = 0;
	for (size_t k = k0; k < m; k++) {	/* cc[k] = sum of c^2 over [k0, k) */
		cc[k] = acc;
		acc += (double)c[k] * c[k];
		c[k] = fabsf(c[k]);
		if (c[k] / s->e1 > bq)
			bq = c[k] / s->e1;
	}
	cc[m] = acc;
	for (size_t k = k0; k < m; k++) {
		double q = c[k] / s->e1, zk;
		size_t w0 = k > k0 + W ? k - W : k0, w1 = k > k0 + G ? k - G : k0;

		if (q <= QC_LPC_RATIO || w1 <= w0 || w1 - w0 < W_min)
			continue;
		zk = c[k] / sqrt((cc[w1] - cc[w0]) / (double)(w1 - w0) + 1e-300);
		if (zk > bz) {
			bz = zk;
			best = k;
		}
	}
	if (bz < 0)
		return bq;
	*z = bz;
	return c[best] / s->e1;
}

double qc_double_lpc(const float *x, size_t n, size_t trig, double fs, double *work,
		     double *z)
{
	const size_t p = QC_LPC_ORDER;
	double *r = work, *a = work + (p + 1);
	/* the error and the correlation in float: twice the SIMD width, ample precision */
	float *e = (float *)(work + 2 * (p + 1)), *c = e + n;
	double *cum = work + 2 * (p + 1) + n;	/* after e and c (floats) */
	size_t L = (size_t)(0.0005 * fs), guard = (size_t)(0.002 * fs), near = (size_t)(0.001 * fs);
	size_t fit = (size_t)(0.2 * fs), k1 = 0, lo, hi, from;
	double e1 = 0;
	struct spike sp;

	*z = 0;
	if (L < 4)
		L = 4;
	if (n < 4 * p || n < trig + 2 * guard + 4 * p)
		return 0;
	/*
	 * Fit the free decay after the impact (up to 200 ms of it: the ringing
	 * the predictor must whiten), so the spike does not bias the fit.
	 */
	from = trig + guard;
	if (fit > n - from)
		fit = n - from;
	if (fit_predictor(x, from, fit, p, r, a) < 0)
		return 0;
	prediction_error(x, n, a, p, e, cum);
	/* the first impact: the most energetic window near the trigger */
	lo = trig > near ? trig - near : 0;
	hi = trig + near;
	for (size_t k = lo; k <= hi && k + L <= n; k++)
		if (energy(cum, k, L) > e1) {
			e1 = energy(cum, k, L);
			k1 = k;
		}
	if (!(e1 > 0) || k1 + guard + L > n)
		return 0;
	/*
	 * Matched filter: correlate the rest of the error with the first
	 * spike. By Cauchy-Schwarz |c| <= sqrt(E e1) for a window of energy E,
	 * so while no window could reach QC_LPC_RATIO the correlation is not
	 * computed at all; from 10 ms before the first window that could, it is
	 * computed everywhere.
	 *
	 * A second impact is a large spike (ratio) that also jumps out of the
	 * error just before it (local z): the correlation against its RMS over
	 * the 10 ms that end 0.5 ms before (1 ms of it at least). A slowly
	 * decaying error after a long first pulse, or a predictor that leaves
	 * much unwhitened, is large but does not jump.
	 */
	sp = (struct spike){
		.e = e, .c = c, .cum = cum, .cc = cum + n + 1, .L = L, .k1 = k1, .from = k1 + guard,
		.m = n - L + 1 - (k1 + guard), .e1 = e1, .fs = fs,
	};
	return second_spike(&sp, z);
}

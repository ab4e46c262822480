/*
 * qc.c - quality checks of one impact record (see qc.h).
 */
#include "qc.h"

#include <errno.h>
#include <math.h>

bool qc_overload(const float *x, size_t n, double full_scale)
{
	float hi = -INFINITY, lo = INFINITY;
	size_t run_hi = 0, run_lo = 0, best_hi = 0, best_lo = 0;

	for (size_t k = 0; k < n; k++) {
		if (fabs(x[k]) >= QC_OVERLOAD_FRACTION * full_scale)
			return true;
		if (x[k] > hi)
			hi = x[k];
		if (x[k] < lo)
			lo = x[k];
	}
	/* second pass: runs of samples equal to the record's extremes */
	for (size_t k = 0; k < n; k++) {
		run_hi = x[k] == hi ? run_hi + 1 : 0;
		run_lo = x[k] == lo ? run_lo + 1 : 0;
		if (run_hi > best_hi)
			best_hi = run_hi;
		if (run_lo > best_lo)
			best_lo = run_lo;
	}
	if (best_hi >= QC_FLAT_RUN && fabs(hi) >= 0.25 * full_scale)
		return true;
	if (best_lo >= QC_FLAT_RUN && fabs(lo) >= 0.25 * full_scale)
		return true;
	return false;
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
	return 2 * n + 1 + 2 * (QC_LPC_ORDER + 1);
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

double qc_double_lpc(const float *x, size_t n, size_t trig, double fs, double *work,
		     double *z)
{
	const size_t p = QC_LPC_ORDER;
	double *r = work, *a = work + (p + 1), *e = work + 2 * (p + 1), *cum = e + n;
	size_t L = (size_t)(0.0005 * fs), guard = (size_t)(0.003 * fs), near = (size_t)(0.001 * fs);
	size_t k1 = 0, lo, hi, cnt = 0;
	double e1 = 0, c1, c2 = 0, sum2 = 0;

	*z = 0;
	if (L < 4)
		L = 4;
	if (n < 4 * p || n < trig + 2 * guard + 4 * p)
		return 0;
	/* fit the free decay after the impact, so the spike does not bias the fit */
	for (size_t lag = 0; lag <= p; lag++) {
		double acc = 0;

		for (size_t k = trig + guard + lag; k < n; k++)
			acc += (double)x[k] * (double)x[k - lag];
		r[lag] = acc;
	}
	r[0] *= 1.0 + 1e-9;	/* white-noise floor: keeps the recursion stable */
	if (qc_levinson(r, a, p) < 0)
		return 0;
	/* prediction error, and its cumulative energy */
	cum[0] = 0;
	for (size_t k = 0; k < n; k++) {
		double acc = 0;

		if (k >= p)
			for (size_t j = 0; j <= p; j++)
				acc += a[j] * (double)x[k - j];
		e[k] = acc;
		cum[k + 1] = cum[k] + acc * acc;
	}
	/* the first impact: the most energetic window near the trigger */
	lo = trig > near ? trig - near : 0;
	hi = trig + near;
	for (size_t k = lo; k <= hi && k + L <= n; k++)
		if (cum[k + L] - cum[k] > e1) {
			e1 = cum[k + L] - cum[k];
			k1 = k;
		}
	if (!(e1 > 0))
		return 0;
	/* matched filter: correlate the rest of the error with the first spike */
	c1 = e1;
	for (size_t k = k1 + guard; k + L <= n; k++) {
		double c = 0;

		for (size_t j = 0; j < L; j++)
			c += e[k + j] * e[k1 + j];
		sum2 += c * c;
		cnt++;
		if (fabs(c) > c2)
			c2 = fabs(c);
	}
	if (cnt == 0)
		return 0;
	*z = sum2 > 0 ? c2 / sqrt(sum2 / (double)cnt) : 0;
	return c2 / c1;
}

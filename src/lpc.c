/*
 * lpc.c - linear prediction of one signal (see lpc.h).
 */
#include "lpc.h"

#include <errno.h>
#include <math.h>
#include <stddef.h>

#define LPC_BLOCK 64	/* frames of the prediction error held in registers across the taps */

void lpc_energy(const float *e, size_t n, double *cum)
{
	cum[0] = 0;
	for (size_t k = 0; k < n; k++)
		cum[k + 1] = cum[k] + (double)e[k] * e[k];
}

/*
 * Built twice, for AVX2 and for any x86-64, chosen at load: the same
 * single-precision multiplies and adds in the same order either way (no
 * FMA: C11 does not contract), so the same floats, only wider. Not under
 * ThreadSanitizer: its runtime is not up yet when the loader runs the
 * choice (an ifunc resolver), which then faults.
 */
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(__SANITIZE_THREAD__)
__attribute__((target_clones("avx2", "default")))
#endif
void lpc_error(const float *restrict x, size_t n, const double *a, size_t p, float *restrict e,
	       double *restrict cum)
{
	float af[LPC_MAX_ORDER + 1];

	for (size_t j = 0; j <= p; j++)
		af[j] = (float)a[j];
	/*
	 * LPC_BLOCK frames at a time, the taps in order (so every e[k] is summed
	 * as x[k] + a1 x[k-1] + a2 x[k-2] ..., the same floats either way):
	 * the sums stay in registers, only x is loaded per tap.
	 */
	for (size_t k0 = 0; k0 < n; k0 += LPC_BLOCK) {
		if (k0 >= p && k0 + LPC_BLOCK <= n) {
			float acc[LPC_BLOCK];

			for (size_t i = 0; i < LPC_BLOCK; i++)
				acc[i] = x[k0 + i];
			for (size_t j = 1; j <= p; j++) {
				const float *xs = x + k0 - j;
				float aj = af[j];

				for (size_t i = 0; i < LPC_BLOCK; i++)
					acc[i] += aj * xs[i];
			}
			for (size_t i = 0; i < LPC_BLOCK; i++)
				e[k0 + i] = acc[i];
			continue;
		}
		for (size_t k = k0; k < n && k < k0 + LPC_BLOCK; k++) {	/* before the record: at rest */
			float acc = x[k];

			for (size_t j = 1; j <= p && j <= k; j++)
				acc += af[j] * x[k - j];
			e[k] = acc;
		}
	}
	lpc_energy(e, n, cum);
}

#define LPC_NOISE_SAMPLES 1023
/* Quickselect. */
double lpc_median(double *v, size_t m)
{
	size_t lo = 0, hi, want = m / 2;

	if (m == 0)
		return 0;
	for (hi = m - 1; lo < hi;) {
		double pivot = v[(lo + hi) / 2], t;
		size_t a = lo, b = hi;

		while (a <= b) {
			while (v[a] < pivot)
				a++;
			while (v[b] > pivot)
				b--;
			if (a <= b) {
				t = v[a], v[a] = v[b], v[b] = t;
				a++;
				if (b == 0)
					break;
				b--;
			}
		}
		if (want <= b)
			hi = b;
		else if (want >= a)
			lo = a;
		else
			break;
	}
	return v[want];
}

/* No window: a lightly damped decay cut at its start is not smeared (autocorrelation smears it). */
int lpc_burg(const float *x, size_t N, size_t p, const unsigned char *skip, double *a, double *f,
	     double *b)
{
	double tmp[LPC_MAX_ORDER + 1];

	if (p > LPC_MAX_ORDER || N <= 2 * p)
		return -EDOM;
	for (size_t k = 0; k < N; k++)
		f[k] = b[k] = x[k];
	a[0] = 1.0;
	for (size_t i = 1; i <= p; i++)
		a[i] = 0.0;
	for (size_t m = 1; m <= p; m++) {
		double num = 0, den = 0, km;

		for (size_t k = m; k < N; k++) {
			if (skip && skip[k])
				continue;
			num += f[k] * b[k - 1];
			den += f[k] * f[k] + b[k - 1] * b[k - 1];
		}
		if (!(den > 0))
			return m == 1 ? -EDOM : 0;	/* predicted exactly: keep what we have */
		km = -2.0 * num / den;
		for (size_t i = 0; i <= m; i++)
			tmp[i] = a[i];
		for (size_t i = 1; i <= m; i++)
			a[i] = tmp[i] + km * tmp[m - i];
		for (size_t k = N - 1; k >= m; k--) {
			double fk = f[k];

			f[k] = fk + km * b[k - 1];
			b[k] = b[k - 1] + km * fk;
		}
	}
	return 0;
}

void lpc_error_at(const float *x, size_t from, size_t len, const double *a, size_t p, double *e)
{
	size_t k0 = 0;

	/* LPC_BLOCK frames at a time (each summed in the taps' order, as one at a time would) */
	for (; k0 + LPC_BLOCK <= len; k0 += LPC_BLOCK) {
		const float *xk = x + from + k0;
		double acc[LPC_BLOCK];

		for (size_t i = 0; i < LPC_BLOCK; i++)
			acc[i] = xk[i];
		for (size_t j = 1; j <= p; j++) {
			double aj = a[j];

			for (size_t i = 0; i < LPC_BLOCK; i++)
				acc[i] += aj * xk[(ptrdiff_t)i - (ptrdiff_t)j];
		}
		for (size_t i = 0; i < LPC_BLOCK; i++)
			e[k0 + i] = acc[i];
	}
	for (size_t k = k0; k < len; k++) {
		double acc = x[from + k];

		for (size_t j = 1; j <= p; j++)
			acc += a[j] * x[from + k - j];
		e[k] = acc;
	}
}

int lpc_fit(const float *x, size_t n, size_t from, size_t fit, size_t p, double burst, double *a,
	    double *scratch, size_t cap, unsigned char *skip)
{
	double *e1 = scratch, v[LPC_NOISE_SAMPLES], thr;
	size_t m = 0, step, skipped = 0, until = 0;

	if (fit > n - from)
		fit = n - from;
	if (fit > cap / 2)
		fit = cap / 2;
	if (lpc_burg(x + from, fit, p, NULL, a, scratch, scratch + fit) < 0)
		return -EDOM;
	if (!isfinite(burst))
		return 0;	/* one fit, bursts and all */
	/*
	 * A second impact inside the fit window is not free decay: where the
	 * first fit's error bursts out of its noise (burst deviations), and
	 * for an order after, the samples are left out of a second fit.
	 */
	lpc_error_at(x, from, fit, a, p, e1);
	step = fit / LPC_NOISE_SAMPLES + 1;
	for (size_t k = 0; k < fit && m < LPC_NOISE_SAMPLES; k += step)
		v[m++] = e1[k] * e1[k];
	thr = burst * burst * lpc_median(v, m) / 0.4549;
	for (size_t k = 0; k < fit; k++) {
		if (e1[k] * e1[k] > thr)
			until = k + p + 1;
		skip[k] = k < until;
		skipped += skip[k];
	}
	if (skipped > 0 && skipped < fit / 2 &&
	    lpc_burg(x + from, fit, p, skip, a, scratch, scratch + fit) < 0)
		return -EDOM;
	return 0;
}

double lpc_noise(const float *e, size_t from, size_t n)
{
	double v[LPC_NOISE_SAMPLES];
	size_t m = 0, step = (n - from) / LPC_NOISE_SAMPLES + 1;

	for (size_t k = from; k < n && m < LPC_NOISE_SAMPLES; k += step)
		v[m++] = (double)e[k] * e[k];
	return lpc_median(v, m) / 0.4549;	/* median of a chi-square(1): 0.4549 sigma^2 */
}

/*
 * lpc.h - linear prediction of one sampled signal: Burg's predictor of a
 * free decay, fitted again without the bursts of its error, the
 * prediction error with its prefix energy, and a robust noise floor.
 *
 * It whitens: a predictor fitted to a structure's free decay annihilates
 * its modes, so what the decay does not explain (an impact) stands out of
 * the error. It does not decide anything, allocate, or keep state: every
 * buffer is the caller's. Any thread.
 *
 * Invariant: lpc_error gives the same floats on every x86-64 (the AVX2
 * build sums the same terms in the same order as the plain one).
 */
#ifndef IMPACTD_LPC_H
#define IMPACTD_LPC_H

#include <stddef.h>

#define LPC_MAX_ORDER 48	/* a predictor's order at most */

/*
 * Burg's method: the order-p predictor a [p + 1] (a[0] = 1) of x [N] that
 * minimises the forward and backward errors together, minimum phase by
 * construction; frames k with skip[k] set (skip [N], or NULL) are left out
 * of the sums. f, b: scratch [N] doubles each. 0, or -EDOM when N <= 2 p,
 * p > LPC_MAX_ORDER or x is silent.
 */
int lpc_burg(const float *x, size_t N, size_t p, const unsigned char *skip, double *a, double *f,
	     double *b);
/*
 * The order-p predictor a [p + 1] of the free decay in x [n]: fit frames
 * of it from `from` (x holds p frames before), by lpc_burg, then again
 * without the frames where that fit's error is more than burst deviations
 * out of its noise, and the p frames after each (a second impact inside
 * the window is not free decay); burst INFINITY: the first fit only. scratch: cap doubles (the fit is cut to
 * cap / 2 frames); skip: a byte per frame of the fit. 0, or -EDOM.
 */
int lpc_fit(const float *x, size_t n, size_t from, size_t fit, size_t p, double burst, double *a,
	    double *scratch, size_t cap, unsigned char *skip);
/*
 * The prediction error e [n] of x [n] under a [p + 1] (frames before x[0]
 * taken as rest), and its prefix energy cum [n + 1] (lpc_energy).
 */
void lpc_error(const float *restrict x, size_t n, const double *a, size_t p, float *restrict e,
	       double *restrict cum);
/*
 * The same error in doubles, for len frames of x from `from` (x holding p
 * frames before), into e [len]: summed as lpc_fit sums it.
 */
void lpc_error_at(const float *x, size_t from, size_t len, const double *a, size_t p, double *e);
/* The prefix energy cum [n + 1] of e [n]: the energy of [i, j) is cum[j] - cum[i]. */
void lpc_energy(const float *e, size_t n, double *cum);
/* The median of v [m], reordering v; 0 for m = 0. */
double lpc_median(double *v, size_t m);
/* e's noise variance: the median of e^2 over up to 1023 frames spread over [from, n), as a variance. */
double lpc_noise(const float *e, size_t from, size_t n);

#endif

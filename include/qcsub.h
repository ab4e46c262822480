/*
 * qcsub.h - a second impact in the responses by the modal subspace test.
 *
 * After the first contact a response is modal: damped oscillations that a
 * long linear predictor A (order qcsub_order, its error e = A x given by
 * the caller) annihilates. A second impact at lag tau adds the first
 * response again, delayed and scaled, so around tau every mode's amplitude
 * and phase jump. For each lag the test takes a window of 2 QCSUB_WIN_S
 * around it, removes what the modes can explain there (the projection off
 * the predictor's null space, through R = A A' over the window's rows,
 * with a share QCSUB_BETA of white noise for what the predictor misses),
 * and correlates the rest with the first impact's own rows, each channel
 * weighted by its noise. That is the likelihood ratio test of "modes + a
 * x1(t - tau) + noise" against "modes + noise" in white noise: it sees the
 * whole jump of the modes, not only the new contact's spike, so a 0.3
 * rebound at 1 % noise stands 15 to 40 deviations out where the spike
 * alone stands 4 to 6 (with a window before the lag of 2 ms or more;
 * with 0.5 to 1 ms of it, 6 to 28). It needs the window before
 * the lag free of the first contact, so it starts at QCSUB_FROM_S, and
 * searches the lags the caller gives it (qc.c takes two ranges, each
 * with its own predictor).
 *
 * It does not whiten, find the first impact or decide the verdict (qc.c
 * does), and never allocates. Invariant: no window reaches back to less
 * than tsafe frames after the first impact's onset.
 */
#ifndef IMPACTD_QCSUB_H
#define IMPACTD_QCSUB_H

#include <stddef.h>

#define QCSUB_SPAN_S 0.0025	/* [s] the long predictor's span: its order is this times fs */
#define QCSUB_ORDER 48		/* its order at most (40 at QCSUB_DECIMATE_HZ) */
#define QCSUB_FAR_S 0.003	/* [s] lags from this: its fit leaves out ... */
#define QCSUB_BURST 3.0	/* ... error this many deviations out (lpc_fit) */
#define QCSUB_FROM_S 0.001	/* [s] lags from this after the first onset */
#define QCSUB_SAFE_S 0.00075	/* [s] the first contact is over this long after its onset */
#define QCSUB_WIN_S 0.005	/* [s] a lag's window before it, and the template after */
#define QCSUB_STEP_S 0.00025	/* [s] the window before a lag grows by this (one template each) */
#define QCSUB_BETA 0.7		/* white noise's share of the window covariance */
#define QCSUB_ROWS 160		/* a window's rows at most (120 at QCSUB_DECIMATE_HZ) */
#define QCSUB_NEAR 0.9		/* lags whose bound reaches this of the ratio limit are correlated */
#define QCSUB_SHAPE 0.35	/* its shape limit: a window of 10 ms holds more noise than the spike test's */

/* One response channel, whitened by the long predictor. */
struct qcsub_chan {
	const float *e;		/* the prediction error [n] */
	const double *cum;	/* its prefix energy [n + 1]: cum[k] = sum of e^2 before k */
	const double *a;	/* the predictor [p + 1], a[0] = 1, minimum phase */
	size_t p;		/* its order, <= QCSUB_ORDER */
	double noise;		/* e's noise variance per sample, > 0 */
	double *work;		/* scratch [QCSUB_WORK] */
};

#define QCSUB_WORK ((QCSUB_ORDER + 4) * QCSUB_ROWS)	/* doubles of scratch per channel */

/* A lag's statistics: amplitude ratio, shape (cosine in R's metric), z; lag in frames. */
struct qcsub_cand {
	double q, shape, z;
	long lag;		/* after t0; -1: none */
};

/*
 * The test runs on the record brought down by halves to QCSUB_DECIMATE_HZ
 * or less (at most QCSUB_DECIMATE_MAX times): the modes whose jump it
 * sees lie below 6 kHz, and a predictor of 2.5 ms then has a quarter of
 * the order and the windows a quarter of the rows, per halving.
 */
#define QCSUB_DECIMATE_HZ 16000.0
#define QCSUB_DECIMATE_MAX 8
#define QCSUB_HALFBAND 63	/* taps of the last half-band low-pass, odd */
#define QCSUB_HALFBAND_EARLY 23	/* of those before it: their aliases fall above the last one's band */

/*
 * y [n / 2] = x [n] through a half-band low-pass of `taps` (odd, at most
 * QCSUB_HALFBAND; Blackman window, zero phase, the ends held) and every
 * second sample: y[j] is x at frame 2 j. tmp: scratch [n / 2]; none of
 * the three may overlap. Returns n / 2.
 */
size_t qcsub_decimate(const float *x, size_t n, float *y, float *tmp, int taps);

/* The long predictor's order at fs [Hz]: QCSUB_SPAN_S fs, within 8..QCSUB_ORDER. */
size_t qcsub_order(double fs);

/*
 * Search lags [lo, hi) frames after t0 (the first impact's onset; lo from
 * QCSUB_SAFE_S fs on, the window then reaching the record's end n at
 * most), over nch channels ch at fs [Hz]. *any: the lag of the
 * largest ratio; *pass: the largest ratio whose q, shape and z all exceed
 * lim's (lag -1 when none). Lags whose Cauchy-Schwarz bound stays below
 * lim->q are skipped; *most gets the largest bound seen. Returns 0, or
 * -EDOM when a predictor's window covariance is not positive definite.
 * Any thread; the channels' scratch is its own.
 */
int qcsub_search(struct qcsub_chan *ch, size_t nch, size_t n, size_t t0, double fs, size_t lo,
		 size_t hi, const struct qcsub_cand *lim, struct qcsub_cand *pass, struct qcsub_cand *any,
		 double *most);

#endif

/*
 * qcsub.c - the modal subspace test for a second impact (see qcsub.h).
 *
 * A window of N frames around a lag has M = N - p rows of prediction
 * error, each a full stencil of the predictor inside the window. White
 * noise of variance s2 gives those rows the covariance s2 A A' (banded
 * Toeplitz, its band the predictor's autocorrelation); what the predictor
 * misses adds roughly white error, so R = (1 - beta) A A' + beta rho_0 I.
 * With t = R^-1 e1 (e1: the first impact's rows, zero before its onset):
 *   C = t' e_lag, E = e1' t, W = e_lag' R^-1 e_lag (each over the channels,
 *   divided by the channel's s2), q = C / E, shape = C / sqrt(E W),
 *   z = C / sqrt(E).
 * R is Toeplitz, so the band Cholesky factor of the longest window serves
 * every shorter one: its leading block.
 */
#include "qcsub.h"

#include <errno.h>
#include <lapacke.h>
#include <math.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* The half-band low-pass of `taps` (odd): its taps at odd offsets 1, 3, ... (g), and its centre. */
static double halfband(int taps, double *g)
{
	int H = taps / 2;
	double h[QCSUB_HALFBAND], sum = 0;

	/* the ideal half-band, sin(pi k / 2) / (pi k), under a Blackman window */
	for (int i = 0; i < taps; i++) {
		int k = i - H;
		double w = 0.42 - 0.5 * cos(2 * M_PI * i / (taps - 1)) + 0.08 * cos(4 * M_PI * i / (taps - 1));

		h[i] = (k == 0 ? 0.5 : sin(M_PI * k / 2) / (M_PI * k)) * w;
		sum += h[i];
	}
	for (int k = 1; k <= H; k += 2)
		g[k / 2] = h[H + k] / sum;
	return h[H] / sum;
}

/*
 * y[j] += g (t[j - i - 1] + t[j + i]) for j in [lo, hi): one tap pair of
 * the half-band on the odd frames t. Built for AVX2 and for any x86-64,
 * the same float operations in the same order either way (as qc.c's
 * prediction error), so the same floats.
 */
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(__SANITIZE_THREAD__)
__attribute__((target_clones("avx2", "default")))
#endif
static void tap_pair(float *restrict y, const float *restrict t, float g, size_t i, size_t lo, size_t hi)
{
	for (size_t j = lo; j < hi; j++)
		y[j] += g * (t[j - i - 1] + t[j + i]);
}

/* t[j - i - 1] + t[j + i] at an end, where a frame beyond the record is its first or last. */
static float end_pair(const float *x, size_t n, const float *t, size_t m, int i, size_t j)
{
	return (j >= (size_t)i + 1 ? t[j - (size_t)i - 1] : x[0]) + (j + (size_t)i < m ? t[j + (size_t)i] : x[n - 1]);
}

size_t qcsub_decimate(const float *restrict x, size_t n, float *restrict y, float *restrict tmp, int taps)
{
	double gd[QCSUB_HALFBAND / 4 + 1];
	int G = (taps / 2 + 1) / 2;
	float c;
	size_t m = n / 2;

	if (taps < 3 || taps > QCSUB_HALFBAND || taps % 2 == 0)
		taps = QCSUB_HALFBAND, G = (taps / 2 + 1) / 2;
	c = (float)halfband(taps, gd);
	for (size_t j = 0; j < m; j++) {	/* the odd frames apart: the sums below run along j */
		tmp[j] = x[2 * j + 1];
		y[j] = c * x[2 * j];
	}
	/* y[j] += g[i] (x[2 j - 2 i - 1] + x[2 j + 2 i + 1]): odd frames j - i - 1 and j + i */
	for (int i = 0; i < G; i++) {
		size_t lo = (size_t)i + 1, hi = m > (size_t)i ? m - (size_t)i : 0;
		float g = (float)gd[i];

		if (lo >= hi)	/* a record shorter than the filter: all of it is ends */
			lo = hi = m;
		tap_pair(y, tmp, g, (size_t)i, lo, hi);
		for (size_t j = 0; j < lo; j++)	/* the ends held */
			y[j] += g * end_pair(x, n, tmp, m, i, j);
		for (size_t j = hi; j < m; j++)
			y[j] += g * end_pair(x, n, tmp, m, i, j);
	}
	return m;
}

size_t qcsub_order(double fs)
{
	size_t p = (size_t)lround(QCSUB_SPAN_S * fs);

	return p < 8 ? 8 : p > QCSUB_ORDER ? QCSUB_ORDER : p;
}

/* A channel's scratch: R's band factor, t, e1 and a window's copy. */
struct side {
	double *ab;		/* [(p + 1) M], column-major lower band */
	double *t;		/* [M] */
	double *e1;		/* [M] */
	double *v;		/* [M] */
	double s2;		/* the record's noise variance per sample */
	double e1t, tn;		/* e1' t, |t| */
};

static struct side side_of(const struct qcsub_chan *c)
{
	return (struct side){ .ab = c->work, .t = c->work + (QCSUB_ORDER + 1) * QCSUB_ROWS,
			      .e1 = c->work + (QCSUB_ORDER + 2) * QCSUB_ROWS,
			      .v = c->work + (QCSUB_ORDER + 3) * QCSUB_ROWS };
}

/* Factor R over M rows into s->ab; the noise per sample from e's. 0 or -EDOM. */
static int factor(const struct qcsub_chan *c, struct side *s, size_t M)
{
	size_t p = c->p, ld = p + 1;
	double rho0 = 0;

	for (size_t i = 0; i <= p; i++)
		rho0 += c->a[i] * c->a[i];
	for (size_t d = 0; d <= p; d++) {
		double r = 0;

		for (size_t i = 0; i + d <= p; i++)
			r += c->a[i] * c->a[i + d];
		r = (1 - QCSUB_BETA) * r + (d == 0 ? QCSUB_BETA * rho0 : 0);
		for (size_t j = 0; j < M; j++)
			s->ab[j * ld + d] = r;
	}
	s->s2 = c->noise / rho0;	/* white noise through A: rho_0 times its variance */
	return LAPACKE_dpbtrf_work(LAPACK_COL_MAJOR, 'L', (lapack_int)M, (lapack_int)p, s->ab,
				   (lapack_int)ld) == 0 ? 0 : -EDOM;
}

/* b = R_M^-1 b, with the leading block of the factor. */
static void solve(const struct qcsub_chan *c, const struct side *s, size_t M, double *b)
{
	LAPACKE_dpbtrs_work(LAPACK_COL_MAJOR, 'L', (lapack_int)M, (lapack_int)c->p, 1, s->ab,
			    (lapack_int)(c->p + 1), b, (lapack_int)M);
}

/* The first impact's rows for a window of B frames before the lag: e1, t = R^-1 e1. */
static void template_rows(const struct qcsub_chan *c, struct side *s, size_t t0, size_t B, size_t M)
{
	long j0 = (long)c->p - (long)B;

	for (size_t r = 0; r < M; r++) {
		long j = j0 + (long)r;

		s->t[r] = s->e1[r] = j < 0 ? 0.0 : (double)c->e[t0 + (size_t)j];
	}
	solve(c, s, M, s->t);
	s->e1t = s->tn = 0;
	for (size_t r = 0; r < M; r++) {
		s->e1t += s->e1[r] * s->t[r];
		s->tn += s->t[r] * s->t[r];
	}
	s->tn = sqrt(s->tn);
}

/* The sum of a [M] times y [M]. */
static double dot(const double *a, const float *y, size_t M)
{
	double acc = 0;

	for (size_t r = 0; r < M; r++)
		acc += a[r] * y[r];
	return acc;
}

/* C of the window whose rows start at frame k. */
static double corr(const struct qcsub_chan *ch, const struct side *sd, size_t nch, size_t k, size_t M)
{
	double C = 0;

	for (size_t c = 0; c < nch; c++)
		C += dot(sd[c].t, ch[c].e + k, M) / sd[c].s2;
	return C;
}

/* W of the window whose rows start at frame k: what the modes leave of it. */
static double resid(const struct qcsub_chan *ch, struct side *sd, size_t nch, size_t k, size_t M)
{
	double W = 0;

	for (size_t c = 0; c < nch; c++) {
		const float *y = ch[c].e + k;

		for (size_t r = 0; r < M; r++)
			sd[c].v[r] = y[r];
		solve(&ch[c], &sd[c], M, sd[c].v);
		W += dot(sd[c].v, y, M) / sd[c].s2;
	}
	return W;
}

/*
 * The window's energy, weighted: |C| <= sqrt(T) sqrt(this) by Cauchy-Schwarz
 * over rows and channels at once, where T = sum |t|^2 / s2 (no root per lag).
 */
static double energy_at(const struct qcsub_chan *ch, const double *inv, size_t nch, size_t k, size_t M)
{
	double b = 0;

	for (size_t c = 0; c < nch; c++)
		b += (ch[c].cum[k + M] - ch[c].cum[k]) * inv[c];
	return b;
}

/* One lag's correlation, kept until its neighbours are known. */
struct lagc {
	double C, E;		/* C: NAN when the bound skipped it */
	size_t k, M;
	long lag;
};

/* The search's state. */
struct search {
	const struct qcsub_chan *ch;
	struct side *sd;
	size_t nch;
	const struct qcsub_cand *lim;
	struct qcsub_cand *pass, *any;
	struct lagc best;	/* any's window, for its shape at the end */
	long lo, hi;		/* the lags searched: [lo, hi) */
};

/*
 * Lag b between a and c: a candidate when it is a local peak of C. The
 * lag grid falls between the true delay's frames, so at a peak C is read
 * at its top by a parabola through the three (the ratio would otherwise
 * come out low by up to a tenth).
 */
static void consider(struct search *s, const struct lagc *a, const struct lagc *b, const struct lagc *c)
{
	double C = b->C, W, q, z;

	if (isnan(C) || b->lag < s->lo || b->lag >= s->hi)
		return;
	if (!isnan(a->C) && !isnan(c->C) && a->E == b->E && c->E == b->E) {
		double curv = a->C - 2 * C + c->C;

		if (C < a->C || C < c->C)
			return;	/* not a peak: its neighbour is the candidate */
		if (curv < 0)
			C -= (a->C - c->C) * (a->C - c->C) / (8 * curv);
	}
	q = C / b->E;
	z = C / sqrt(b->E);
	if (q > s->any->q) {	/* its shape when the search is over */
		*s->any = (struct qcsub_cand){ q, 0, z, b->lag };
		s->best = *b;
	}
	if (q <= s->lim->q || q <= s->pass->q || z <= s->lim->z)
		return;
	W = resid(s->ch, s->sd, s->nch, b->k, b->M);
	if (C / sqrt(b->E * W + 1e-300) > s->lim->shape)
		*s->pass = (struct qcsub_cand){ q, C / sqrt(b->E * W + 1e-300), z, b->lag };
}

int qcsub_search(struct qcsub_chan *ch, size_t nch, size_t n, size_t t0, double fs, size_t lo,
		 size_t hi, const struct qcsub_cand *lim, struct qcsub_cand *pass, struct qcsub_cand *any,
		 double *most)
{
	struct side sd[16];
	struct search st = { ch, sd, nch, lim, pass, any, { NAN, 0, 0, 0, -1 }, 0, 0 };
	struct lagc l[3] = { { NAN, 0, 0, 0, -1 }, { NAN, 0, 0, 0, -1 }, { NAN, 0, 0, 0, -1 } };
	size_t p = ch[0].p, A = (size_t)(QCSUB_WIN_S * fs), Bmax, lastB = 0;
	size_t tsafe = (size_t)ceil(QCSUB_SAFE_S * fs), step = (size_t)(QCSUB_STEP_S * fs);
	double E = 0, T = 0, inv[16], most2 = 0;

	*pass = *any = (struct qcsub_cand){ 0, 0, 0, -1 };
	*most = 0;
	if (nch == 0 || nch > sizeof(sd) / sizeof(sd[0]))
		return -EINVAL;
	if (2 * A > QCSUB_ROWS + p)
		A = (QCSUB_ROWS + p) / 2;
	Bmax = A;
	if (step == 0 || step > Bmax)
		step = Bmax;
	for (size_t c = 0; c < nch; c++) {
		sd[c] = side_of(&ch[c]);
		if (ch[c].p != p || factor(&ch[c], &sd[c], A + Bmax - p) < 0)
			return -EDOM;
		inv[c] = 1.0 / sd[c].s2;
	}
	if (lo <= tsafe)
		lo = tsafe + 1;
	st.lo = (long)lo;
	st.hi = hi < n ? (long)hi : (long)n;
	/* from a frame early to a frame late: the range's ends have both neighbours */
	for (size_t lag = lo - 1; lag <= hi && t0 + lag + A <= n; lag++) {
		size_t B = (lag - tsafe) / step * step;
		double bound;

		B = B < Bmax ? B : Bmax;
		if (B != lastB) {	/* the template of this window's length */
			E = T = 0;
			for (size_t c = 0; c < nch; c++) {
				template_rows(&ch[c], &sd[c], t0, B, B + A - p);
				E += sd[c].e1t * inv[c];
				T += sd[c].tn * sd[c].tn * inv[c];
			}
			lastB = B;
			if (!(E > 0))
				return 0;
		}
		l[0] = l[1], l[1] = l[2];
		l[2] = (struct lagc){ NAN, E, t0 + lag + p - B, B + A - p, (long)lag };
		bound = T * energy_at(ch, inv, nch, l[2].k, l[2].M) / (E * E);	/* the ratio's, squared */
		most2 = bound > most2 ? bound : most2;
		if (bound > QCSUB_NEAR * QCSUB_NEAR * lim->q * lim->q)	/* a peak's neighbours too */
			l[2].C = corr(ch, sd, nch, l[2].k, l[2].M);
		consider(&st, &l[0], &l[1], &l[2]);
	}
	l[0] = l[1], l[1] = l[2], l[2].C = NAN;
	consider(&st, &l[0], &l[1], &l[2]);
	*most = sqrt(most2);
	if (any->lag >= 0) {	/* its shape, with its template */
		size_t B = st.best.M + p - A;

		for (size_t c = 0; c < nch && B != lastB; c++)
			template_rows(&ch[c], &sd[c], t0, B, st.best.M);
		any->shape = any->q * st.best.E / sqrt(st.best.E * resid(ch, sd, nch, st.best.k, st.best.M) +
						       1e-300);
	}
	return 0;
}

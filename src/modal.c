/*
 * modal.c - modal parameters by curve fitting (see modal.h).
 */
#include "modal_int.h"

#include <errno.h>
#include <lapacke.h>
#include <math.h>
#include <stdbool.h>
#include <stdlib.h>
#include <string.h>

/*
 * The least-squares data, factored once for every order up to N. For each
 * channel o the real matrix A = [X Y_o] (rows: each line's real part, then
 * its imaginary part; X[f][j] = w_f^j, Y_o[f][j] = -g H_o(f) w_f^j, g = 1 /
 * the channel's RMS) with its columns interleaved, x_0 y_0 x_1 y_1 ..., is
 * factored A = Q R: the leading 2 (n + 1) columns are order n's problem, so
 * the leading block of R is order n's R. R comes from the Cholesky factor
 * of A^T A, whose blocks are Toeplitz (each entry a sum over the lines of
 * w^m, g H w^m or g^2 |H|^2 w^m, m the difference of the two columns'
 * powers): O(lines x N) to form instead of the QR's O(lines x N^2). That
 * squares A's condition number, so when the factor's reciprocal condition
 * (LAPACK's estimate) is under MODAL_GRAM_RCOND (data with almost no noise,
 * an exact model) A itself is QR-factored (Householder) instead.
 */
#define MODAL_GRAM_RCOND 1e-12
struct factored {
	size_t k2;			/* 2 (N + 1): R's size */
	size_t nch;			/* channels factored (the silent ones left out) */
	double *R;			/* [nch][k2 * k2], column-major, upper triangular */
	double rms[MODAL_MAX_CH];	/* each factored channel's RMS (its data were divided by it) */
};

static void unfactor(struct factored *F)
{
	free(F->R);
	F->R = NULL;
}

/*
 * R [k2 * k2] (column-major, upper) of channel o's A (see above) from A^T
 * A: 0, or -EDOM when A^T A is too ill-conditioned to stand for A (R is
 * then left zero), -ENOMEM.
 */
static int gram(const struct modal_data *d, size_t o, int N, double rms, double *R)
{
	size_t k = (size_t)N + 1, k2 = 2 * k, M = 2 * (size_t)N + 1;
	double complex *S0 = calloc(M, sizeof(*S0)), *S1 = calloc(M, sizeof(*S1));
	double complex *S2 = calloc(M, sizeof(*S2));
	double anorm, rcond = 0;
	int rc = -ENOMEM;

	if (!S0 || !S1 || !S2)
		goto out;
	for (size_t f = 0; f < d->nf; f++) {	/* S(m) at S[N + m], m = -N .. N */
		double complex step = cexp(-I * 2 * M_PI * d->f_hz[f] * d->dt), hg = -d->h[o][f] / rms;
		double complex wp = 1, wm = 1;
		double a2 = creal(hg * conj(hg));

		for (size_t m = 0; m <= (size_t)N; m++, wp *= step, wm *= conj(step)) {
			S0[N + m] += wp;
			S1[N + m] += hg * wp;
			S2[N + m] += a2 * wp;
			if (m > 0) {
				S0[N - m] += wm;
				S1[N - m] += hg * wm;
				S2[N - m] += a2 * wm;
			}
		}
	}
	for (size_t j = 0; j < k; j++)		/* row 2j (x_j) and 2j+1 (y_j), column 2l, 2l+1 */
		for (size_t l = 0; l < k; l++) {
			size_t m = N + l - j, mt = N + j - l;	/* the columns' power difference, and its opposite */

			R[(2 * l) * k2 + 2 * j] = creal(S0[m]);
			R[(2 * l + 1) * k2 + 2 * j] = creal(S1[m]);
			R[(2 * l) * k2 + 2 * j + 1] = creal(S1[mt]);
			R[(2 * l + 1) * k2 + 2 * j + 1] = creal(S2[m]);
		}
	anorm = LAPACKE_dlange(LAPACK_COL_MAJOR, '1', (lapack_int)k2, (lapack_int)k2, R, (lapack_int)k2);
	rc = LAPACKE_dpotrf(LAPACK_COL_MAJOR, 'U', (lapack_int)k2, R, (lapack_int)k2) == 0 &&
	     LAPACKE_dpocon(LAPACK_COL_MAJOR, 'U', (lapack_int)k2, R, (lapack_int)k2, anorm, &rcond) == 0 &&
	     rcond >= MODAL_GRAM_RCOND ? 0 : -EDOM;
	for (size_t c = 0; c < k2; c++)		/* below the diagonal: zero (all of it, on failure) */
		for (size_t r = rc == 0 ? c + 1 : 0; r < k2; r++)
			R[c * k2 + r] = 0;
out:
	free(S0);
	free(S1);
	free(S2);
	return rc;
}

static int factor(const struct modal_data *d, int N, struct factored *F)
{
	size_t k2 = 2 * ((size_t)N + 1), rows = 2 * d->nf;
	double *A = NULL, *tau = malloc(sizeof(double) * k2);	/* A: the QR fallback's, if needed */
	int rc = 0;

	F->k2 = k2;
	F->nch = 0;
	F->R = calloc(d->nch * k2 * k2, sizeof(double));
	if (d->nch > MODAL_MAX_CH) {
		rc = -EINVAL;
		goto out;
	}
	if (!tau || !F->R) {
		rc = -ENOMEM;
		goto out;
	}
	for (size_t o = 0; o < d->nch; o++) {
		double rms = 0, *R = F->R + F->nch * k2 * k2;

		for (size_t f = 0; f < d->nf; f++)
			rms += creal(d->h[o][f] * conj(d->h[o][f]));
		rms = sqrt(rms / (double)d->nf);
		if (!(rms > 0))
			continue;	/* a silent channel adds nothing */
		F->rms[F->nch] = rms;
		if ((rc = gram(d, o, N, rms, R)) == 0) {
			F->nch++;
			continue;
		}
		if (rc != -EDOM)
			goto out;
		/* the Gram matrix was too ill-conditioned: the QR of [X Y] itself (2 nf x k2) */
		if (A == NULL && (A = malloc(sizeof(double) * rows * k2)) == NULL) {
			rc = -ENOMEM;
			goto out;
		}
		rc = 0;
		for (size_t f = 0; f < d->nf; f++) {	/* column-major: A[col * rows + row] */
			double complex step = cexp(-I * 2 * M_PI * d->f_hz[f] * d->dt), wj = 1;
			double complex hg = -d->h[o][f] / rms;

			for (size_t j = 0; 2 * j < k2; j++, wj *= step) {
				A[2 * j * rows + f] = creal(wj);
				A[2 * j * rows + d->nf + f] = cimag(wj);
				A[(2 * j + 1) * rows + f] = creal(hg * wj);
				A[(2 * j + 1) * rows + d->nf + f] = cimag(hg * wj);
			}
		}
		if (LAPACKE_dgeqrf(LAPACK_COL_MAJOR, (lapack_int)rows, (lapack_int)k2, A, (lapack_int)rows,
				   tau) != 0) {
			rc = -EDOM;
			goto out;
		}
		for (size_t c = 0; c < k2; c++)
			for (size_t r = 0; r <= c; r++)
				R[c * k2 + r] = A[c * rows + r];
		F->nch++;
	}
	if (F->nch == 0)
		rc = -EDOM;
out:
	free(A);
	free(tau);
	if (rc < 0)
		unfactor(F);
	return rc;
}

/*
 * Order n's denominator alpha [n + 1], alpha[n] = 1, and each channel's
 * numerator beta [nch][n + 1], from F. Per channel, the leading block of R
 * with its columns put back as [x_0..x_n | y_0..y_n] is triangularised
 * again, [T11 T12; 0 T22]: T22 is what remains once the numerator is
 * eliminated (min over beta of |X beta + Y alpha| = |T22 alpha|, at beta =
 * -T11^-1 T12 alpha). The T22 of every channel, stacked, are solved for
 * alpha by least squares with alpha[n] = 1 (QR again, not the normal
 * equations: an exact model leaves a residual that forming them would
 * cancel away). 0 or a negative errno.
 */
static int denominator(const struct factored *F, int n, double *alpha, double *beta)
{
	size_t k = (size_t)n + 1, m = 2 * k, ld = F->nch * k;
	double *B = malloc(sizeof(double) * m * m * F->nch), *tau = malloc(sizeof(double) * m);
	double *G = calloc(ld * k, sizeof(double)), *rhs = calloc(ld > k ? ld : k, sizeof(double));
	int rc = 0;

	if (!B || !tau || !G || !rhs) {
		rc = -ENOMEM;
		goto out;
	}
	for (size_t o = 0; o < F->nch; o++) {
		const double *R = F->R + o * F->k2 * F->k2;
		double *Bo = B + o * m * m;

		for (size_t j = 0; j < k; j++)	/* x_j to column j, y_j to column k + j */
			for (size_t r = 0; r < m; r++) {
				Bo[j * m + r] = R[(2 * j) * F->k2 + r];
				Bo[(k + j) * m + r] = R[(2 * j + 1) * F->k2 + r];
			}
		if (LAPACKE_dgeqrf(LAPACK_COL_MAJOR, (lapack_int)m, (lapack_int)m, Bo, (lapack_int)m,
				   tau) != 0) {
			rc = -EDOM;
			goto out;
		}
		for (size_t j = 0; j < k; j++)	/* T22 into G's rows o k .. o k + k - 1 */
			for (size_t i = 0; i <= j; i++)
				G[j * ld + o * k + i] = Bo[(k + j) * m + k + i];
	}
	for (size_t i = 0; i < ld; i++)		/* min |G[:, 0:n] alpha[0:n] + G[:, n]| */
		rhs[i] = -G[(size_t)n * ld + i];
	if (LAPACKE_dgels(LAPACK_COL_MAJOR, 'N', (lapack_int)ld, n, 1, G, (lapack_int)ld, rhs,
			  (lapack_int)(ld > k ? ld : k)) != 0) {
		rc = -EDOM;
		goto out;
	}
	for (int i = 0; i < n; i++)
		alpha[i] = rhs[i];
	alpha[n] = 1.0;
	for (size_t o = 0; o < F->nch; o++) {	/* T11 beta = -T12 alpha */
		const double *Bo = B + o * m * m;
		double *b = beta + o * k;

		for (size_t i = 0; i < k; i++) {
			b[i] = 0;
			for (size_t j = 0; j < k; j++)
				b[i] -= Bo[(k + j) * m + i] * alpha[j];
		}
		if (LAPACKE_dtrtrs(LAPACK_COL_MAJOR, 'U', 'N', 'N', (lapack_int)k, 1, Bo, (lapack_int)m, b,
				   (lapack_int)k) != 0) {
			rc = -EDOM;
			goto out;
		}
	}
out:
	free(B);
	free(tau);
	free(G);
	free(rhs);
	return rc;
}

/* A pole with its shape at one order: each channel's numerator at the pole. */
struct opole {
	struct modal_pole p;
	double complex phi[MODAL_MAX_CH];
};

int modal_int_by_frequency(const void *a, const void *b)
{
	double fa = ((const struct modal_pole *)a)->freq_hz, fb = ((const struct modal_pole *)b)->freq_hz;

	return (fa > fb) - (fa < fb);
}

bool modal_int_same(const struct modal_pole *p, const struct modal_pole *q)
{
	return fabs(p->freq_hz - q->freq_hz) <= fmax(MODAL_SAME, 0.2 * fmax(p->zeta, q->zeta)) * p->freq_hz;
}

void modal_pole_set(struct modal_pole *p, double complex lambda)
{
	p->lambda = lambda;
	p->freq_hz = cabs(lambda) / (2 * M_PI);
	p->zeta = -creal(lambda) / cabs(lambda);
}

const char *modal_status_name(int status)
{
	static const char *const names[] = { [MODAL_NEW] = "new", [MODAL_FREQ] = "frequency",
					     [MODAL_DAMP] = "damping", [MODAL_ALL] = "stable" };

	return status >= 0 && status <= MODAL_ALL ? names[status] : NULL;
}

static int by_frequency(const void *a, const void *b)
{
	return modal_int_by_frequency(&((const struct opole *)a)->p, &((const struct opole *)b)->p);
}

/* Order n's poles from F (see modal_lscf), with their shapes. */
static int poles_of(const struct modal_data *d, const struct factored *F, int n, struct opole *poles,
		    size_t max)
{
	double alpha[MODAL_MAX_ORDER + 1], *C, wr[MODAL_MAX_ORDER], wi[MODAL_MAX_ORDER], *beta;
	double f_lo, f_hi;
	size_t count = 0, k = (size_t)n + 1;
	int rc;

	if ((beta = malloc(sizeof(double) * F->nch * k)) == NULL)
		return -ENOMEM;
	if ((rc = denominator(F, n, alpha, beta)) < 0)
		goto out;
	/* the roots: the eigenvalues of the monic polynomial's companion matrix */
	rc = -ENOMEM;
	if ((C = calloc((size_t)n * (size_t)n, sizeof(double))) == NULL)
		goto out;
	for (int i = 1; i < n; i++)
		C[(size_t)i * (size_t)n + (size_t)(i - 1)] = 1.0;
	for (int i = 0; i < n; i++)
		C[(size_t)i * (size_t)n + (size_t)(n - 1)] = -alpha[i];
	rc = LAPACKE_dgeev(LAPACK_ROW_MAJOR, 'N', 'N', n, C, n, wr, wi, NULL, 1, NULL, 1);
	free(C);
	if (rc != 0) {
		rc = -EDOM;
		goto out;
	}
	f_lo = d->f_hz[0];
	f_hi = d->f_hz[d->nf - 1];
	for (int i = 0; i < n && count < max; i++) {
		double complex w = wr[i] + I * wi[i], lambda = -clog(w) / d->dt;
		struct opole *op = &poles[count];

		if (!(cimag(lambda) > 0) || !(creal(lambda) < 0))
			continue;	/* the conjugate half, or a growing pole */
		op->p = (struct modal_pole){ .stable = 1, .order = n, .status = MODAL_NEW };
		modal_pole_set(&op->p, lambda);
		if (op->p.freq_hz < f_lo || op->p.freq_hz > f_hi)
			continue;
		for (size_t o = 0; o < F->nch; o++) {	/* the residue, but for a factor all share */
			double complex num = 0, wj = 1;

			for (size_t j = 0; j < k; j++, wj *= w)
				num += beta[o * k + j] * wj;
			op->phi[o] = num * F->rms[o];
		}
		count++;
	}
	qsort(poles, count, sizeof(*poles), by_frequency);
	rc = (int)count;
out:
	free(beta);
	return rc;
}

/* The arguments every fit checks: 0 or -EINVAL. */
static int check(const struct modal_data *d, int n)
{
	if (d == NULL || d->nch == 0 || n < 2 || n > MODAL_MAX_ORDER || n % 2 ||
	    d->nf < (size_t)n + 1 || !(d->dt > 0))
		return -EINVAL;
	return 0;
}

int modal_lscf(const struct modal_data *d, int n, struct modal_pole *poles, size_t max)
{
	struct factored F;
	int rc;

	struct opole *op;

	if ((rc = check(d, n)) < 0)
		return rc;
	if ((op = malloc(sizeof(*op) * (size_t)n)) == NULL)
		return -ENOMEM;
	if ((rc = factor(d, n, &F)) == 0)
		rc = poles_of(d, &F, n, op, (size_t)n);
	for (int i = 0; i < rc && (size_t)i < max; i++)
		poles[i] = op[i].p;
	if (rc > (int)max)
		rc = (int)max;
	free(op);
	unfactor(&F);
	return rc;
}

/* The modal assurance criterion of two shapes over nch channels, [0, 1]. */
static double mac(const double complex *a, const double complex *b, size_t nch)
{
	double complex ab = 0;
	double aa = 0, bb = 0;

	for (size_t o = 0; o < nch; o++) {
		ab += a[o] * conj(b[o]);
		aa += creal(a[o] * conj(a[o]));
		bb += creal(b[o] * conj(b[o]));
	}
	return aa > 0 && bb > 0 ? creal(ab * conj(ab)) / (aa * bb) : 0;
}

/*
 * Pole p of one order against the order below's [nq]: its status, and its
 * run (one more than its match's when it is stable in all three).
 */
static void stabilise(struct opole *p, const struct opole *q, int nq, size_t nch)
{
	const struct opole *best = NULL;

	for (int j = 0; j < nq; j++)	/* the nearest in frequency, within MODAL_DF */
		if (fabs(p->p.freq_hz - q[j].p.freq_hz) <= MODAL_DF * q[j].p.freq_hz &&
		    (!best || fabs(p->p.freq_hz - q[j].p.freq_hz) < fabs(p->p.freq_hz - best->p.freq_hz)))
			best = &q[j];
	if (best == NULL)
		return;
	p->p.status = MODAL_FREQ;
	if (fabs(p->p.zeta - best->p.zeta) > MODAL_DZETA * best->p.zeta)
		return;
	p->p.status = MODAL_DAMP;
	if (mac(p->phi, best->phi, nch) < MODAL_MAC)
		return;
	p->p.status = MODAL_ALL;
	p->p.stable = best->p.stable + 1;
}

/* Is p a mode of modes [nm] already, found at another order? */
static bool taken(const struct modal_pole *modes, size_t nm, const struct modal_pole *p)
{
	for (size_t m = 0; m < nm; m++)
		if (modal_int_same(&modes[m], p))
			return true;
	return false;
}

int modal_modes(const struct modal_data *d, int max_order, struct modal_pole *modes, size_t max,
		struct modal_chart *chart)
{
	struct opole *ord[MODAL_MAX_ORDER / 2 + 1] = { NULL };
	int cnt[MODAL_MAX_ORDER / 2 + 1] = { 0 }, levels = 0, rc = 0;
	struct factored F = { 0 };
	size_t nm = 0;

	if (max_order > MODAL_MAX_ORDER)
		max_order = MODAL_MAX_ORDER;
	if (chart)
		chart->n = 0;
	if ((rc = check(d, max_order)) < 0 || (rc = factor(d, max_order, &F)) < 0)
		return rc;
	for (int n = 2; n <= max_order; n += 2, levels++) {
		if ((ord[levels] = malloc(sizeof(struct opole) * (size_t)n)) == NULL) {
			rc = -ENOMEM;
			goto out;
		}
		if ((cnt[levels] = poles_of(d, &F, n, ord[levels], (size_t)n)) < 0) {
			rc = cnt[levels];
			goto out;
		}
		for (int i = 0; levels > 0 && i < cnt[levels]; i++)
			stabilise(&ord[levels][i], ord[levels - 1], cnt[levels - 1], F.nch);
		for (int i = 0; chart && i < cnt[levels] && chart->n < chart->cap; i++)
			chart->p[chart->n++] = ord[levels][i].p;
	}
	/* each mode once: where its run is longest, the same pole at other orders left out */
	for (;;) {
		const struct modal_pole *best = NULL;

		for (int l = 0; l < levels; l++)
			for (int i = 0; i < cnt[l]; i++) {
				const struct modal_pole *p = &ord[l][i].p;

				if (p->stable >= MODAL_STABLE && p->zeta <= MODAL_MAX_ZETA &&
				    !taken(modes, nm, p) && (!best || p->stable > best->stable))
					best = p;
			}
		if (best == NULL || nm == max)
			break;
		modes[nm++] = *best;
	}
	qsort(modes, nm, sizeof(*modes), modal_int_by_frequency);
	rc = (int)nm;
out:
	for (int l = 0; l < levels + 1 && l <= MODAL_MAX_ORDER / 2; l++)
		free(ord[l]);
	unfactor(&F);
	return rc;
}

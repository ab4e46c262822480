/*
 * modal.c - modal parameters by curve fitting (see modal.h).
 */
#include "modal.h"

#include <errno.h>
#include <lapacke.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/*
 * The denominator's coefficients alpha [n + 1], alpha[n] = 1. For each
 * channel o the real least-squares matrix [X Y_o] (rows: each line's real
 * part, then its imaginary part; X[f][j] = w_f^j, Y_o[f][j] = -g H_o(f)
 * w_f^j, g = 1 / the channel's RMS) is QR-factored; the block R22 of its R
 * is what remains of the problem once the numerator is eliminated (min
 * over beta of |X beta + Y alpha| = |R22 alpha|). The blocks of every
 * channel, stacked, are solved for alpha in the least-squares sense with
 * alpha[n] = 1 (QR again, not the normal equations: an exact model leaves
 * a residual that forming them would cancel away). 0 or a negative errno.
 */
static int denominator(const struct modal_data *d, int n, double *alpha)
{
	size_t k = (size_t)n + 1, rows = 2 * d->nf, nch = 0;
	double *A = malloc(sizeof(double) * rows * 2 * k), *tau = malloc(sizeof(double) * 2 * k);
	double *G = calloc(d->nch * k * k, sizeof(double)), *rhs = calloc(d->nch * k, sizeof(double));
	int rc = 0;

	if (!A || !tau || !G || !rhs) {
		rc = -ENOMEM;
		goto out;
	}
	for (size_t o = 0; o < d->nch; o++) {
		double rms = 0;

		for (size_t f = 0; f < d->nf; f++)
			rms += creal(d->h[o][f] * conj(d->h[o][f]));
		rms = sqrt(rms / (double)d->nf);
		if (!(rms > 0))
			continue;	/* a silent channel adds nothing */
		for (size_t f = 0; f < d->nf; f++) {	/* column-major: A[col * rows + row] */
			double complex step = cexp(-I * 2 * M_PI * d->f_hz[f] * d->dt), wj = 1;
			double complex hg = -d->h[o][f] / rms;

			for (size_t j = 0; j < k; j++, wj *= step) {
				A[j * rows + f] = creal(wj);
				A[j * rows + d->nf + f] = cimag(wj);
				A[(k + j) * rows + f] = creal(hg * wj);
				A[(k + j) * rows + d->nf + f] = cimag(hg * wj);
			}
		}
		if (LAPACKE_dgeqrf(LAPACK_COL_MAJOR, (lapack_int)rows, (lapack_int)(2 * k), A,
				   (lapack_int)rows, tau) != 0) {
			rc = -EDOM;
			goto out;
		}
		/* R22 (upper triangular, k x k) into G's rows nch*k.., column-major over all rows */
		for (size_t j = 0; j < k; j++)
			for (size_t i = 0; i <= j; i++)
				G[j * (d->nch * k) + nch * k + i] = A[(k + j) * rows + k + i];
		nch++;
	}
	if (nch == 0) {
		rc = -EDOM;
		goto out;
	}
	/* min |G[:, 0:n] alpha[0:n] + G[:, n]| */
	{
		lapack_int m = (lapack_int)(nch * k), ld = (lapack_int)(d->nch * k);

		for (lapack_int i = 0; i < m; i++)
			rhs[i] = -G[(size_t)n * (size_t)ld + (size_t)i];
		if (LAPACKE_dgels(LAPACK_COL_MAJOR, 'N', m, n, 1, G, ld, rhs, ld > m ? ld : m) != 0) {
			rc = -EDOM;
			goto out;
		}
		for (int i = 0; i < n; i++)
			alpha[i] = rhs[i];
		alpha[n] = 1.0;
	}
out:
	free(A);
	free(tau);
	free(G);
	free(rhs);
	return rc;
}

static int by_frequency(const void *a, const void *b)
{
	double fa = ((const struct modal_pole *)a)->freq_hz, fb = ((const struct modal_pole *)b)->freq_hz;

	return (fa > fb) - (fa < fb);
}

int modal_lscf(const struct modal_data *d, int n, struct modal_pole *poles, size_t max)
{
	double alpha[MODAL_MAX_ORDER + 1], *C, wr[MODAL_MAX_ORDER], wi[MODAL_MAX_ORDER];
	double f_lo, f_hi;
	size_t count = 0;
	int rc;

	if (d == NULL || d->nch == 0 || n < 2 || n > MODAL_MAX_ORDER || n % 2 || d->nf < (size_t)n ||
	    !(d->dt > 0))
		return -EINVAL;
	if ((rc = denominator(d, n, alpha)) < 0)
		return rc;
	/* the roots: the eigenvalues of the monic polynomial's companion matrix */
	if ((C = calloc((size_t)n * (size_t)n, sizeof(double))) == NULL)
		return -ENOMEM;
	for (int i = 1; i < n; i++)
		C[(size_t)i * (size_t)n + (size_t)(i - 1)] = 1.0;
	for (int i = 0; i < n; i++)
		C[(size_t)i * (size_t)n + (size_t)(n - 1)] = -alpha[i];
	rc = LAPACKE_dgeev(LAPACK_ROW_MAJOR, 'N', 'N', n, C, n, wr, wi, NULL, 1, NULL, 1);
	free(C);
	if (rc != 0)
		return -EDOM;
	f_lo = d->f_hz[0];
	f_hi = d->f_hz[d->nf - 1];
	for (int i = 0; i < n && count < max; i++) {
		double complex w = wr[i] + I * wi[i], lambda = -clog(w) / d->dt;
		struct modal_pole p = { .lambda = lambda, .stable = 1 };

		if (!(cimag(lambda) > 0) || !(creal(lambda) < 0))
			continue;	/* the conjugate half, or a growing pole */
		p.freq_hz = cabs(lambda) / (2 * M_PI);
		p.zeta = -creal(lambda) / cabs(lambda);
		if (p.freq_hz < f_lo || p.freq_hz > f_hi)
			continue;
		poles[count++] = p;
	}
	qsort(poles, count, sizeof(*poles), by_frequency);
	return (int)count;
}

/* Is p within the stabilisation's tolerances of q? */
static int close_to(const struct modal_pole *p, const struct modal_pole *q)
{
	return fabs(p->freq_hz - q->freq_hz) <= MODAL_DF * q->freq_hz &&
	       fabs(p->zeta - q->zeta) <= MODAL_DZETA * q->zeta;
}

int modal_modes(const struct modal_data *d, int max_order, struct modal_pole *modes, size_t max)
{
	struct modal_pole *ord[MODAL_MAX_ORDER / 2 + 1] = { NULL };
	int cnt[MODAL_MAX_ORDER / 2 + 1] = { 0 }, levels = 0, rc = 0;
	size_t nm = 0;

	if (max_order > MODAL_MAX_ORDER)
		max_order = MODAL_MAX_ORDER;
	for (int n = 2; n <= max_order; n += 2, levels++) {
		struct modal_pole *prev = levels ? ord[levels - 1] : NULL;

		if ((ord[levels] = calloc((size_t)n, sizeof(struct modal_pole))) == NULL) {
			rc = -ENOMEM;
			goto out;
		}
		if ((cnt[levels] = modal_lscf(d, n, ord[levels], (size_t)n)) < 0) {
			rc = cnt[levels];
			goto out;
		}
		/* each pole's run: one more than its match's at the order below */
		for (int i = 0; i < cnt[levels]; i++)
			for (int j = 0; prev && j < cnt[levels - 1]; j++)
				if (close_to(&ord[levels][i], &prev[j]) &&
				    prev[j].stable + 1 > ord[levels][i].stable)
					ord[levels][i].stable = prev[j].stable + 1;
	}
	/* from the highest order down: each mode once, where it is stable last */
	for (int l = levels - 1; l >= 0; l--)
		for (int i = 0; i < cnt[l] && nm < max; i++) {
			const struct modal_pole *p = &ord[l][i];
			int seen = 0;

			if (p->stable < MODAL_STABLE || p->zeta > MODAL_MAX_ZETA)
				continue;
			for (size_t m = 0; m < nm && !seen; m++)	/* the same pole, at another order */
				seen = fabs(modes[m].freq_hz - p->freq_hz) <= MODAL_SAME * p->freq_hz;
			if (!seen)
				modes[nm++] = *p;
		}
	qsort(modes, nm, sizeof(*modes), by_frequency);
	rc = (int)nm;
out:
	for (int l = 0; l < levels + 1 && l <= MODAL_MAX_ORDER / 2; l++)
		free(ord[l]);
	return rc;
}

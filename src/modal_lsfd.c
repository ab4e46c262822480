/*
 * modal_lsfd.c - the modal model with its poles given: the residues by
 * linear least squares (LSFD), and the poles refined by nonlinear least
 * squares over that model (see modal.h).
 *
 * The model of channel o is Phi(lambda) c_o: for mode r the columns
 * 1/(jw - l_r) + 1/(jw - l_r*) and j/(jw - l_r) - j/(jw - l_r*), whose real
 * coefficients are Re and Im of the residue A_or, then the residual terms
 * L_o (real, imaginary) and U_o / (jw)^2 (real, imaginary). Phi is the same
 * for every channel; each complex line is two real rows (real parts first,
 * then imaginary parts). Phi is QR-factored once per set of poles, and
 * every channel's coefficients, residual and projection come from that one
 * factorisation (LAPACK: dgeqrf, dormqr, dtrtrs, dgels).
 */
#include "modal_int.h"

#include <errno.h>
#include <lapacke.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define REFINE_ITER 30		/* Gauss-Newton steps at most */
#define REFINE_TOL 1e-10	/* a step that lowers the cost by less than this, relatively: done */

/* The work of one model: Phi factored, its coefficients and residuals. */
struct lsfd {
	const struct modal_data *d;
	size_t nm, ncol, rows;
	double *Phi;			/* [rows * ncol], then its QR */
	double *tau;			/* [ncol] */
	double *C;			/* [rows * nch]: Q^T H, then the coefficients on top */
	double *Rz;			/* [rows * nch]: the residuals */
	double cost;			/* sum of the residuals' squares */
};

static void basis(const struct modal_data *d, const double complex *lam, size_t nm, double *Phi,
		  size_t rows)
{
	for (size_t f = 0; f < d->nf; f++) {
		double complex jw = I * 2 * M_PI * d->f_hz[f], col[4];

		for (size_t r = 0; r < nm; r++) {
			double complex p = 1 / (jw - lam[r]), q = 1 / (jw - conj(lam[r]));

			col[0] = p + q;
			col[1] = I * (p - q);
			for (int k = 0; k < 2; k++) {
				Phi[(2 * r + k) * rows + f] = creal(col[k]);
				Phi[(2 * r + k) * rows + d->nf + f] = cimag(col[k]);
			}
		}
		col[0] = 1;
		col[1] = I;
		col[2] = 1 / (jw * jw);
		col[3] = I / (jw * jw);
		for (size_t k = 0; k < 4; k++) {
			Phi[(2 * nm + k) * rows + f] = creal(col[k]);
			Phi[(2 * nm + k) * rows + d->nf + f] = cimag(col[k]);
		}
	}
}

/* Apply Q^T (trans 'T') or Q ('N') of the factored Phi to X [rows * n]. */
static int apply_q(const struct lsfd *m, char trans, double *X, size_t n)
{
	return LAPACKE_dormqr(LAPACK_COL_MAJOR, 'L', trans, (lapack_int)m->rows, (lapack_int)n,
			      (lapack_int)m->ncol, m->Phi, (lapack_int)m->rows, m->tau, X,
			      (lapack_int)m->rows) == 0 ? 0 : -EDOM;
}

/* X := (I - Q Q^T) X: the part of X [rows * n] the model's columns cannot make. */
static int project(const struct lsfd *m, double *X, size_t n)
{
	int rc;

	if ((rc = apply_q(m, 'T', X, n)) < 0)
		return rc;
	for (size_t j = 0; j < n; j++)
		memset(X + j * m->rows, 0, sizeof(double) * m->ncol);
	return apply_q(m, 'N', X, n);
}

/* The model at poles lam: factor Phi, every channel's coefficients (top of C) and residual. */
static int solve(struct lsfd *m, const double complex *lam)
{
	const struct modal_data *d = m->d;
	size_t rows = m->rows, nch = d->nch;
	int rc;

	basis(d, lam, m->nm, m->Phi, rows);
	if (LAPACKE_dgeqrf(LAPACK_COL_MAJOR, (lapack_int)rows, (lapack_int)m->ncol, m->Phi,
			   (lapack_int)rows, m->tau) != 0)
		return -EDOM;
	for (size_t o = 0; o < nch; o++)
		for (size_t f = 0; f < d->nf; f++) {
			m->C[o * rows + f] = creal(d->h[o][f]);
			m->C[o * rows + d->nf + f] = cimag(d->h[o][f]);
		}
	memcpy(m->Rz, m->C, sizeof(double) * rows * nch);
	if ((rc = project(m, m->Rz, nch)) < 0 || (rc = apply_q(m, 'T', m->C, nch)) < 0)
		return rc;
	if (LAPACKE_dtrtrs(LAPACK_COL_MAJOR, 'U', 'N', 'N', (lapack_int)m->ncol, (lapack_int)nch, m->Phi,
			   (lapack_int)rows, m->C, (lapack_int)rows) != 0)
		return -EDOM;
	m->cost = 0;
	for (size_t i = 0; i < rows * nch; i++)
		m->cost += m->Rz[i] * m->Rz[i];
	return 0;
}

static void lsfd_free(struct lsfd *m)
{
	free(m->Phi);
	free(m->tau);
	free(m->C);
	free(m->Rz);
}

static int lsfd_alloc(struct lsfd *m, const struct modal_data *d, size_t nm)
{
	*m = (struct lsfd){ .d = d, .nm = nm, .ncol = 2 * nm + 4, .rows = 2 * d->nf };
	if (d->nch == 0 || nm == 0 || m->rows < m->ncol + 2 * nm)
		return -EINVAL;
	m->Phi = malloc(sizeof(double) * m->rows * m->ncol);
	m->tau = malloc(sizeof(double) * m->ncol);
	m->C = malloc(sizeof(double) * m->rows * d->nch);
	m->Rz = malloc(sizeof(double) * m->rows * d->nch);
	if (!m->Phi || !m->tau || !m->C || !m->Rz) {
		lsfd_free(m);
		return -ENOMEM;
	}
	return 0;
}

int modal_shapes(const struct modal_data *d, const struct modal_pole *modes, size_t nm,
		 double complex *shapes, double *fit)
{
	double complex lam[2 * MODAL_MAX_ORDER];
	struct lsfd m;
	int rc;

	if (d == NULL || modes == NULL || shapes == NULL || nm > 2 * MODAL_MAX_ORDER)
		return -EINVAL;
	if ((rc = lsfd_alloc(&m, d, nm)) < 0)
		return rc;
	for (size_t r = 0; r < nm; r++)
		lam[r] = modes[r].lambda;
	if ((rc = solve(&m, lam)) == 0)
		for (size_t o = 0; o < d->nch; o++) {
			const double *c = m.C + o * m.rows, *z = m.Rz + o * m.rows;
			double num = 0, den = 0;

			for (size_t r = 0; r < nm; r++)
				shapes[r * d->nch + o] = c[2 * r] + I * c[2 * r + 1];
			for (size_t f = 0; f < d->nf; f++) {
				num += z[f] * z[f] + z[d->nf + f] * z[d->nf + f];
				den += creal(d->h[o][f] * conj(d->h[o][f]));
			}
			if (fit)
				fit[o] = den > 0 ? 1 - num / den : 0;
		}
	lsfd_free(&m);
	return rc;
}

/*
 * The Gauss-Newton step's least squares, reduced: channel by channel the
 * projected Jacobian J_o [rows * np] is QR-factored, and only its R_o [np *
 * np] and Q_o^T z_o (the top np of its residual's rotation) are kept,
 * stacked. The step's problem min |J s - z|^2 + mu |D s|^2 is then the
 * same over the stack (an orthogonal change of rows), whatever the
 * channels: one channel's Jacobian in memory, and each damping tried
 * solves a problem of (nch + 1) np rows, not nch * rows.
 */
struct reduced {
	size_t np, L;			/* unknowns, and the stack's rows: nch * np */
	double *Jo;			/* [rows * np] one channel's Jacobian, then its QR */
	double *z;			/* [rows] its residual, then Q_o^T of it */
	double *tau;			/* [np] */
	double *R;			/* [L * np] the R_o stacked (column-major, leading dimension L) */
	double *c;			/* [L] the Q_o^T z_o stacked */
	double *norm;			/* [np] |column j of J|^2, over every channel */
	double *A, *b;			/* [(L + np) * np], [L + np]: one damped problem */
};

static void reduced_free(struct reduced *q)
{
	free(q->Jo);
	free(q->z);
	free(q->tau);
	free(q->R);
	free(q->c);
	free(q->norm);
	free(q->A);
	free(q->b);
}

static int reduced_alloc(struct reduced *q, const struct lsfd *m)
{
	size_t np = 2 * m->nm, L = m->d->nch * np;

	*q = (struct reduced){ .np = np, .L = L };
	q->Jo = malloc(sizeof(double) * m->rows * np);
	q->z = malloc(sizeof(double) * m->rows);
	q->tau = malloc(sizeof(double) * np);
	q->R = malloc(sizeof(double) * L * np);
	q->c = malloc(sizeof(double) * L);
	q->norm = malloc(sizeof(double) * np);
	q->A = malloc(sizeof(double) * (L + np) * np);
	q->b = malloc(sizeof(double) * (L + np));
	if (!q->Jo || !q->z || !q->tau || !q->R || !q->c || !q->norm || !q->A || !q->b) {
		reduced_free(q);
		*q = (struct reduced){ 0 };
		return -ENOMEM;
	}
	return 0;
}

/*
 * Channel o's projected Jacobian Jo [rows * 2 nm] of the residuals at m's
 * poles lam: for mode r, the model's derivative with respect to Re and Im
 * of lambda_r (its coefficients held), less what the columns of Phi can
 * make (Kaufman's form of variable projection).
 */
static int jacobian(const struct lsfd *m, const double complex *lam, size_t o, double *Jo)
{
	const struct modal_data *d = m->d;
	size_t rows = m->rows;
	const double *c = m->C + o * rows;

	for (size_t r = 0; r < m->nm; r++)
		for (size_t f = 0; f < d->nf; f++) {
			double complex jw = I * 2 * M_PI * d->f_hz[f];
			double complex p = 1 / (jw - lam[r]), q = 1 / (jw - conj(lam[r]));
			double complex s = p * p + q * q, t = I * (p * p - q * q);
			double complex dre = c[2 * r] * s + c[2 * r + 1] * t;
			double complex dim = c[2 * r] * t - c[2 * r + 1] * s;

			Jo[(2 * r) * rows + f] = creal(dre);
			Jo[(2 * r) * rows + d->nf + f] = cimag(dre);
			Jo[(2 * r + 1) * rows + f] = creal(dim);
			Jo[(2 * r + 1) * rows + d->nf + f] = cimag(dim);
		}
	return project(m, Jo, 2 * m->nm);
}

/* The reduced problem q at m's poles lam (see struct reduced). 0 or -EDOM. */
static int reduce(const struct lsfd *m, const double complex *lam, struct reduced *q)
{
	size_t rows = m->rows, np = q->np, L = q->L;
	int rc;

	memset(q->norm, 0, sizeof(double) * np);
	for (size_t o = 0; o < m->d->nch; o++) {
		if ((rc = jacobian(m, lam, o, q->Jo)) < 0)
			return rc;
		memcpy(q->z, m->Rz + o * rows, sizeof(double) * rows);
		if (LAPACKE_dgeqrf(LAPACK_COL_MAJOR, (lapack_int)rows, (lapack_int)np, q->Jo,
				   (lapack_int)rows, q->tau) != 0 ||
		    LAPACKE_dormqr(LAPACK_COL_MAJOR, 'L', 'T', (lapack_int)rows, 1, (lapack_int)np,
				   q->Jo, (lapack_int)rows, q->tau, q->z, (lapack_int)rows) != 0)
			return -EDOM;
		for (size_t j = 0; j < np; j++)
			for (size_t i = 0; i < np; i++) {
				double v = i <= j ? q->Jo[j * rows + i] : 0;

				q->R[j * L + o * np + i] = v;
				q->norm[j] += v * v;
			}
		memcpy(q->c + o * np, q->z, sizeof(double) * np);
	}
	return 0;
}

/* The step of damping mu: min |R s - c|^2 + mu sum_j norm_j s_j^2, into step [np]. 0 or -EDOM. */
static int lm_step(struct reduced *q, double mu, double *step)
{
	size_t np = q->np, L = q->L, ld = L + np;

	memset(q->A, 0, sizeof(double) * ld * np);
	memset(q->b, 0, sizeof(double) * ld);
	for (size_t j = 0; j < np; j++) {
		memcpy(q->A + j * ld, q->R + j * L, sizeof(double) * L);
		q->A[j * ld + L + j] = sqrt(mu * q->norm[j]);
	}
	memcpy(q->b, q->c, sizeof(double) * L);
	if (LAPACKE_dgels(LAPACK_COL_MAJOR, 'N', (lapack_int)ld, (lapack_int)np, 1, q->A,
			  (lapack_int)ld, q->b, (lapack_int)ld) != 0)
		return -EDOM;
	memcpy(step, q->b, sizeof(double) * np);
	return 0;
}

/* Every pole of lam [nm] still decaying, above 0 Hz, and inside the data's band. */
static int admissible(const struct modal_data *d, const double complex *lam, size_t nm)
{
	for (size_t r = 0; r < nm; r++) {
		double f = cabs(lam[r]) / (2 * M_PI);

		if (!(creal(lam[r]) < 0) || !(cimag(lam[r]) > 0) || f < d->f_hz[0] || f > d->f_hz[d->nf - 1])
			return 0;
	}
	return 1;
}

/*
 * The refined poles [n] in increasing frequency, without those past
 * MODAL_MAX_ZETA, and each mode once: two poles the refinement brought
 * together are one, the one stable over more orders kept. Their count.
 */
static size_t settle(struct modal_pole *p, size_t n)
{
	size_t kept = 0;

	qsort(p, n, sizeof(*p), modal_int_by_frequency);
	for (size_t i = 0; i < n; i++) {
		if (!(p[i].zeta <= MODAL_MAX_ZETA))
			continue;
		if (kept && modal_int_same(&p[kept - 1], &p[i])) {
			if (p[i].stable > p[kept - 1].stable)
				p[kept - 1] = p[i];
			continue;
		}
		p[kept++] = p[i];
	}
	return kept;
}

int modal_refine(const struct modal_data *d, struct modal_pole *modes, size_t nm)
{
	double complex lam[2 * MODAL_MAX_ORDER], trial[2 * MODAL_MAX_ORDER];
	struct lsfd m, t;
	struct reduced q = { 0 };
	double step[4 * MODAL_MAX_ORDER], mu = 1e-3;
	int rc;

	if (d == NULL || modes == NULL || nm > 2 * MODAL_MAX_ORDER)
		return -EINVAL;
	if ((rc = lsfd_alloc(&m, d, nm)) < 0)
		return rc;
	if ((rc = lsfd_alloc(&t, d, nm)) < 0) {
		lsfd_free(&m);
		return rc;
	}
	if ((rc = reduced_alloc(&q, &m)) < 0)
		goto out;
	for (size_t r = 0; r < nm; r++)
		lam[r] = modes[r].lambda;
	if ((rc = solve(&m, lam)) < 0)
		goto out;
	for (int it = 0; it < REFINE_ITER && mu < 1e8; it++) {
		double before = m.cost;

		if ((rc = reduce(&m, lam, &q)) < 0)
			goto out;
		for (;;) {	/* damp until the step lowers the cost */
			if ((rc = lm_step(&q, mu, step)) < 0)
				goto out;
			for (size_t r = 0; r < nm; r++)
				trial[r] = lam[r] + step[2 * r] + I * step[2 * r + 1];
			if (admissible(d, trial, nm) && solve(&t, trial) == 0 && t.cost < m.cost)
				break;
			if ((mu *= 10) >= 1e8)
				break;
		}
		if (mu >= 1e8)
			break;
		memcpy(lam, trial, sizeof(lam[0]) * nm);
		{		/* the trial's model is the model now */
			struct lsfd keep = m;

			m = t;
			t = keep;
		}
		mu = fmax(mu / 10, 1e-9);
		if (before - m.cost < REFINE_TOL * before)
			break;
	}
	for (size_t r = 0; r < nm; r++)
		modal_pole_set(&modes[r], lam[r]);
	rc = (int)settle(modes, nm);
out:
	reduced_free(&q);
	lsfd_free(&m);
	lsfd_free(&t);
	return rc;
}

/*
 * fit.c - a run's modes from its H1 or its records (see fit.h).
 */
#include "fit.h"
#include "spec.h"

#include <errno.h>
#include <pthread.h>
#include <stdbool.h>
#include <stddef.h>
#include <fftw3.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

struct fit {
	struct fit_params p;
	size_t nresp;			/* response channels */
	int resp[MODAL_MAX_CH];		/* their positions */
	size_t nb;			/* lines of one spectrum: H1's, or the decay's DFT's */
	size_t skip, len;		/* a record's free decay: from pre + skip, len frames */
	double complex *h[MODAL_MAX_CH];	/* [nb] each: H1, or the records' summed decay's DFT */
	double *sum[MODAL_MAX_CH];		/* [len] each: the records' free decays, summed */
	double *f_hz;			/* [nb] */
	double complex *band[MODAL_MAX_CH];	/* [nb] each: the band's lines handed to modal */
	size_t nrec;			/* records added */
	double *in;			/* [len] */
	fftw_complex *out;		/* [nb] */
	fftw_plan plan;
};

/*
 * The largest length <= n whose prime factors are 2, 3, 5 and 7: FFTW's
 * fast sizes (a record's free decay, 32461 frames by default, is 11 x 13 x
 * 227, which FFTW transforms several times slower). Any length is exact
 * for the model, as long as the data fill it.
 */
static size_t smooth_len(size_t n)
{
	for (; n > 1; n--) {
		size_t m = n;

		for (size_t q = 2; q <= 7; q++)
			while (m % q == 0)
				m /= q;
		if (m == 1)
			return n;
	}
	return n;
}

int fit_create(struct fit **out, const struct fit_params *p)
{
	struct fit *f;

	if (p->nch == 0 || !(p->rate > 0) || p->pre >= p->block)
		return -EINVAL;
	if ((f = calloc(1, sizeof(*f))) == NULL)
		return -ENOMEM;
	f->p = *p;
	for (size_t c = 0; c < p->nch; c++)
		if ((int)c != p->force_ch) {
			if (f->nresp == MODAL_MAX_CH) {
				fit_destroy(f);
				return -EINVAL;
			}
			f->resp[f->nresp++] = (int)c;
		}
	f->skip = (size_t)llround(FIT_SKIP_S * p->rate);
	if (f->nresp == 0 || (f->p.force_ch < 0 && p->pre + f->skip + 64 > p->block)) {
		fit_destroy(f);
		return -EINVAL;
	}
	f->len = f->p.force_ch >= 0 ? p->block : smooth_len(p->block - p->pre - f->skip);
	f->nb = f->len / 2 + 1;
	if ((f->f_hz = malloc(sizeof(double) * f->nb)) == NULL)
		goto nomem;
	for (size_t o = 0; o < f->nresp; o++)
		if ((f->h[o] = calloc(f->nb, sizeof(double complex))) == NULL ||
		    (f->band[o] = malloc(sizeof(double complex) * f->nb)) == NULL ||
		    (p->force_ch < 0 && (f->sum[o] = calloc(f->len, sizeof(double))) == NULL))
			goto nomem;
	if (f->p.force_ch < 0) {
		f->in = fftw_alloc_real(f->len);
		f->out = fftw_alloc_complex(f->nb);
		if (!f->in || !f->out)
			goto nomem;
		f->plan = fftw_plan_dft_r2c_1d((int)f->len, f->in, f->out, FFTW_ESTIMATE);
		if (f->plan == NULL)
			goto nomem;
	}
	*out = f;
	return 0;
nomem:
	fit_destroy(f);
	return -ENOMEM;
}

void fit_destroy(struct fit *f)
{
	if (f == NULL)
		return;
	if (f->plan)
		fftw_destroy_plan(f->plan);
	fftw_free(f->in);
	fftw_free(f->out);
	for (size_t o = 0; o < MODAL_MAX_CH; o++) {
		free(f->h[o]);
		free(f->band[o]);
		free(f->sum[o]);
	}
	free(f->f_hz);
	free(f);
}

void fit_add_record(struct fit *f, const float *rec)
{
	if (f->p.force_ch >= 0)
		return;
	for (size_t o = 0; o < f->nresp; o++) {	/* the DFT is linear: sum now, transform once */
		const float *x = rec + (size_t)f->resp[o] * f->p.block + f->p.pre + f->skip;

		for (size_t k = 0; k < f->len; k++)
			f->sum[o][k] += x[k];
	}
	f->nrec++;
}

void fit_reset(struct fit *f)
{
	if (f->p.force_ch >= 0)
		return;
	for (size_t o = 0; o < f->nresp; o++)
		memset(f->sum[o], 0, sizeof(double) * f->len);
	f->nrec = 0;
}

/* Each channel's summed free decay, transformed: the DFT of the records' average, but for 1/n. */
static void transform_sums(struct fit *f)
{
	for (size_t o = 0; o < f->nresp; o++) {
		memcpy(f->in, f->sum[o], sizeof(double) * f->len);
		fftw_execute(f->plan);
		for (size_t k = 0; k < f->nb; k++)
			f->h[o][k] = f->out[k];	/* complex.h first: fftw_complex is double complex */
	}
}

/* The modal phase collinearity of shape [n]: 1 for a real (normal) mode. */
static double mpc(const double complex *shape, size_t n)
{
	double sxx = 0, syy = 0, sxy = 0;

	for (size_t o = 0; o < n; o++) {
		sxx += creal(shape[o]) * creal(shape[o]);
		syy += cimag(shape[o]) * cimag(shape[o]);
		sxy += creal(shape[o]) * cimag(shape[o]);
	}
	return sxx + syy > 0 ? ((sxx - syy) * (sxx - syy) + 4 * sxy * sxy) / ((sxx + syy) * (sxx + syy)) : NAN;
}

/* The modes' shapes, normalised, with their MPC, and each channel's fit figure. */
static int shapes(const struct modal_data *d, const struct modal_pole *poles, struct fit_result *res)
{
	size_t nm = res->nmodes, nch = d->nch;
	double complex *A = malloc(sizeof(double complex) * nm * nch);
	int rc;

	if (A == NULL)
		return -ENOMEM;
	if ((rc = modal_shapes(d, poles, nm, A, res->fit)) == 0)
		for (size_t r = 0; r < nm; r++) {
			struct fit_mode *m = &res->modes[r];
			double complex top = 0;

			for (size_t o = 0; o < nch; o++)
				if (cabs(A[r * nch + o]) > cabs(top))
					top = A[r * nch + o];
			for (size_t o = 0; o < nch; o++)
				m->shape[o] = top != 0 ? A[r * nch + o] / top : 0;
			m->mpc = mpc(m->shape, nch);
		}
	free(A);
	return rc;
}

/*
 * One fit at a time in the process: Debian's OpenBLAS (serial), behind
 * LAPACK, shares its work buffers between threads, and two fits at once
 * then give results that differ in the last digits from run to run.
 */
static pthread_mutex_t lapack_lock = PTHREAD_MUTEX_INITIALIZER;

int fit_run(struct fit *f, const struct spec *sp, struct fit_result *res)
{
	bool frf = f->p.force_ch >= 0;
	double df = frf ? (sp ? spec_get_df(sp) : 0) : f->p.rate / (double)f->len, decay = 0;
	struct modal_pole poles[FIT_MAX_MODES];
	struct modal_chart chart = { .p = res->chart, .cap = FIT_CHART_MAX };
	struct modal_data d = { .h = (const double complex *const *)f->band, .nch = f->nresp,
				.f_hz = f->f_hz };
	int n, rc;

	memset(res, 0, offsetof(struct fit_result, chart));
	res->nch = f->nresp;
	memcpy(res->ch, f->resp, sizeof(res->ch));
	if (frf ? sp == NULL || spec_get_count(sp) == 0 : f->nrec == 0)
		return 0;
	if (frf) {
		decay = spec_get_decay_rate(sp);
		for (size_t o = 0; o < f->nresp; o++)
			spec_get_h1(sp, (size_t)f->resp[o], f->h[o]);
	} else {
		transform_sums(f);
	}
	for (size_t k = 0; k < f->nb; k++) {
		double fk = (double)k * df;

		if (fk < f->p.fmin || fk > f->p.fmax)
			continue;
		for (size_t o = 0; o < f->nresp; o++)
			f->band[o][d.nf] = f->h[o][k];
		f->f_hz[d.nf++] = fk;
	}
	if (d.nf < 2 * FIT_MAX_ORDER)
		return 0;	/* a band too narrow to fit */
	d.dt = 1.0 / (2 * f->f_hz[d.nf - 1]);	/* the band over the whole circle, as pyEMA does */
	pthread_mutex_lock(&lapack_lock);
	n = modal_modes(&d, FIT_MAX_ORDER, poles, FIT_MAX_MODES, &chart);
	if (n > 0)
		n = modal_refine(&d, poles, (size_t)n);
	rc = n;
	if (n >= 0) {
		res->source = frf ? FIT_H1 : FIT_SPECTRA;
		res->nmodes = (size_t)n;
		res->nchart = chart.n;
		rc = n > 0 ? shapes(&d, poles, res) : 0;
	}
	pthread_mutex_unlock(&lapack_lock);
	if (rc < 0)
		return rc;
	/* the window's decay [1/s] out of every pole */
	for (size_t r = 0; r < res->nmodes; r++) {
		modal_pole_set(&poles[r], poles[r].lambda + decay);
		res->modes[r].freq_hz = poles[r].freq_hz;
		res->modes[r].zeta = poles[r].zeta;
		res->modes[r].stable = poles[r].stable;
	}
	for (size_t i = 0; i < res->nchart; i++)
		modal_pole_set(&res->chart[i], res->chart[i].lambda + decay);
	return (int)res->nmodes;
}

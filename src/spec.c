/*
 * spec.c - spectra and FRFs averaged over impact records (see spec.h).
 */
#include "spec.h"
/* spec.h includes <complex.h> first, so fftw_complex is C99 double complex */
#include "win.h"

#include <errno.h>
#include <fftw3.h>
#include <math.h>
#include <stdbool.h>
#include <stdlib.h>
#include <string.h>

struct spec {
	struct spec_params p;
	size_t nb;		/* bins */
	double dt;		/* [s] */
	double decay;		/* exponential window rate [1/s] */
	double *in;		/* [nfft] FFTW input */
	fftw_complex *out;	/* [nb] FFTW output */
	fftw_plan plan;
	double *w_resp;		/* [nfft] response window */
	double *w_force;	/* [nfft] force window */
	double sumw2_resp;	/* sum of w_resp^2 */
	fftw_complex *fbuf;	/* [nb] current record's force spectrum */
	double *sxx;		/* [nch * nb] sum |X|^2 */
	double complex *sxf;	/* [nch * nb] sum X F* */
	double *noise;		/* [nch] sum of per-record noise variances */
	size_t count;
	/* spec_mark's copy of the sums, for spec_undo */
	double *m_sxx;
	double complex *m_sxf;
	double *m_noise;
	size_t m_count;
	bool marked;
};

int spec_create(struct spec **out, const struct spec_params *p)
{
	struct spec *s;
	size_t n = p->nfft;

	if (n < 64 || n % 2 || !(p->rate > 0) || p->nch == 0 || p->pre >= n ||
	    p->force_ch >= (int)p->nch ||
	    (p->window == SPEC_WIN_EXP && !(p->exp_end > 0 && p->exp_end <= 1)))
		return -EINVAL;
	s = calloc(1, sizeof(*s));
	if (s == NULL)
		return -ENOMEM;
	s->p = *p;
	s->nb = n / 2 + 1;
	s->dt = 1.0 / p->rate;
	s->in = fftw_alloc_real(n);
	s->out = fftw_alloc_complex(s->nb);
	s->fbuf = fftw_alloc_complex(s->nb);
	s->w_resp = malloc(sizeof(double) * n);
	s->w_force = malloc(sizeof(double) * n);
	s->sxx = calloc(p->nch * s->nb, sizeof(double));
	s->sxf = calloc(p->nch * s->nb, sizeof(double complex));
	s->noise = calloc(p->nch, sizeof(double));
	s->m_sxx = calloc(p->nch * s->nb, sizeof(double));
	s->m_sxf = calloc(p->nch * s->nb, sizeof(double complex));
	s->m_noise = calloc(p->nch, sizeof(double));
	if (!s->in || !s->out || !s->fbuf || !s->w_resp || !s->w_force || !s->sxx || !s->sxf ||
	    !s->noise || !s->m_sxx || !s->m_sxf || !s->m_noise)
		goto fail;
	/* plan before filling the buffers: planning may scribble on them */
	s->plan = fftw_plan_dft_r2c_1d((int)n, s->in, s->out, FFTW_ESTIMATE);
	if (s->plan == NULL)
		goto fail;

	if (p->window == SPEC_WIN_EXP) {
		s->decay = win_exp_rate(n, p->pre, p->exp_end, p->rate);
		win_exp(s->w_resp, n, p->pre, s->decay, p->rate);
	} else {
		win_rect(s->w_resp, n);
	}
	if (p->force_ch >= 0) {
		size_t end = p->pre + (size_t)llround(p->force_window * p->rate);
		size_t taper = (size_t)llround(0.25 * p->force_window * p->rate) + 1;

		win_force(s->w_force, n, end, taper);
		for (size_t k = 0; k < n; k++)
			s->w_force[k] *= s->w_resp[k];
	}
	for (size_t k = 0; k < n; k++)
		s->sumw2_resp += s->w_resp[k] * s->w_resp[k];
	{
		/* one pass over a silent record, then reset: every page and cache line
		 * of the per-hit path is touched here, not at the first hit */
		float *zero = calloc(p->nch * n, sizeof(float));

		if (zero == NULL)
			goto fail;
		spec_mark(s);		/* spec_mark's copies are faulted in too */
		spec_add(s, zero);
		free(zero);
		spec_reset(s);
	}
	*out = s;
	return 0;
fail:
	spec_destroy(s);
	return -ENOMEM;
}

void spec_destroy(struct spec *s)
{
	if (s == NULL)
		return;
	if (s->plan)
		fftw_destroy_plan(s->plan);
	fftw_free(s->in);
	fftw_free(s->out);
	fftw_free(s->fbuf);
	free(s->w_resp);
	free(s->w_force);
	free(s->sxx);
	free(s->sxf);
	free(s->noise);
	free(s->m_sxx);
	free(s->m_sxf);
	free(s->m_noise);
	free(s);
}

void spec_reset(struct spec *s)
{
	memset(s->sxx, 0, sizeof(double) * s->p.nch * s->nb);
	memset(s->sxf, 0, sizeof(double complex) * s->p.nch * s->nb);
	memset(s->noise, 0, sizeof(double) * s->p.nch);
	s->count = 0;
	s->marked = false;
}

void spec_mark(struct spec *s)
{
	memcpy(s->m_sxx, s->sxx, sizeof(double) * s->p.nch * s->nb);
	memcpy(s->m_sxf, s->sxf, sizeof(double complex) * s->p.nch * s->nb);
	memcpy(s->m_noise, s->noise, sizeof(double) * s->p.nch);
	s->m_count = s->count;
	s->marked = true;
}

int spec_undo(struct spec *s)
{
	if (!s->marked)
		return -ENOENT;
	memcpy(s->sxx, s->m_sxx, sizeof(double) * s->p.nch * s->nb);
	memcpy(s->sxf, s->m_sxf, sizeof(double complex) * s->p.nch * s->nb);
	memcpy(s->noise, s->m_noise, sizeof(double) * s->p.nch);
	s->count = s->m_count;
	s->marked = false;
	return 0;
}

/* Mean-removed variance of x[a, b). */
static double seg_var(const float *x, size_t a, size_t b)
{
	double m = 0, v = 0;

	for (size_t k = a; k < b; k++)
		m += x[k];
	m /= (double)(b - a);
	for (size_t k = a; k < b; k++)
		v += (x[k] - m) * (x[k] - m);
	return v / (double)(b - a);
}

/* Noise variance of one record: the quieter of the pretrigger and the last eighth. */
static double record_noise(const struct spec *s, const float *x)
{
	size_t n = s->p.nfft, pre = s->p.pre;
	double v = seg_var(x, n - n / 8, n);

	if (pre >= 8) {
		double vp = seg_var(x, 0, pre);

		if (vp < v)
			v = vp;
	}
	return v;
}

static void spec_transform(struct spec *s, const float *x, const double *w)
{
	for (size_t k = 0; k < s->p.nfft; k++)
		s->in[k] = w[k] * (double)x[k] * s->dt;
	fftw_execute(s->plan);
}

void spec_add(struct spec *s, const float *rec)
{
	size_t n = s->p.nfft, nb = s->nb;
	int fc = s->p.force_ch;

	if (fc >= 0) {
		spec_transform(s, rec + (size_t)fc * n, s->w_force);
		memcpy(s->fbuf, s->out, sizeof(fftw_complex) * nb);
	}
	for (size_t c = 0; c < s->p.nch; c++) {
		double *sxx = s->sxx + c * nb;

		s->noise[c] += record_noise(s, rec + c * n);
		if ((int)c == fc) {
			for (size_t k = 0; k < nb; k++)
				sxx[k] += creal(s->fbuf[k]) * creal(s->fbuf[k]) + cimag(s->fbuf[k]) * cimag(s->fbuf[k]);
			continue;
		}
		spec_transform(s, rec + c * n, s->w_resp);
		for (size_t k = 0; k < nb; k++)
			sxx[k] += creal(s->out[k]) * creal(s->out[k]) + cimag(s->out[k]) * cimag(s->out[k]);
		if (fc >= 0) {
			double complex *sxf = s->sxf + c * nb;

			for (size_t k = 0; k < nb; k++) {
				/* X F* = (xr + j xi)(fr - j fi) */
				double xr = creal(s->out[k]), xi = cimag(s->out[k]);
				double fr = creal(s->fbuf[k]), fi = cimag(s->fbuf[k]);

				sxf[k] += (xr * fr + xi * fi) + I * (xi * fr - xr * fi);
			}
		}
	}
	s->count++;
}

size_t spec_get_count(const struct spec *s)
{
	return s->count;
}

size_t spec_get_bins(const struct spec *s)
{
	return s->nb;
}

double spec_get_df(const struct spec *s)
{
	return s->p.rate / (double)s->p.nfft;
}

double spec_get_decay_rate(const struct spec *s)
{
	return s->decay;
}

static int check(const struct spec *s, size_t ch, int frf)
{
	if (s->count == 0)
		return -ENODATA;
	if (ch >= s->p.nch)
		return -EINVAL;
	if (frf && s->p.force_ch < 0)
		return -ENOTSUP;
	if (frf && (int)ch == s->p.force_ch)
		return -EINVAL;
	return 0;
}

int spec_get_amplitude(const struct spec *s, size_t ch, double *a)
{
	int rc = check(s, ch, 0);

	if (rc < 0)
		return rc;
	for (size_t k = 0; k < s->nb; k++)
		a[k] = sqrt(s->sxx[ch * s->nb + k] / (double)s->count);
	return 0;
}

int spec_get_h1(const struct spec *s, size_t ch, double complex *h)
{
	int rc = check(s, ch, 1);
	const double *sff = s->sxx + (size_t)s->p.force_ch * s->nb;

	if (rc < 0)
		return rc;
	for (size_t k = 0; k < s->nb; k++)
		h[k] = sff[k] > 0 ? s->sxf[ch * s->nb + k] / sff[k] : 0;
	return 0;
}

int spec_get_h2(const struct spec *s, size_t ch, double complex *h)
{
	int rc = check(s, ch, 1);

	if (rc < 0)
		return rc;
	for (size_t k = 0; k < s->nb; k++) {
		double complex fx = conj(s->sxf[ch * s->nb + k]);	/* sum F X* */

		h[k] = cabs(fx) > 0 ? s->sxx[ch * s->nb + k] / fx : 0;
	}
	return 0;
}

int spec_get_coherence(const struct spec *s, size_t ch, double *g2)
{
	int rc = check(s, ch, 1);
	const double *sff = s->sxx + (size_t)s->p.force_ch * s->nb;

	if (rc < 0)
		return rc;
	for (size_t k = 0; k < s->nb; k++) {
		double den = sff[k] * s->sxx[ch * s->nb + k];
		double num = creal(s->sxf[ch * s->nb + k]) * creal(s->sxf[ch * s->nb + k]) +
			     cimag(s->sxf[ch * s->nb + k]) * cimag(s->sxf[ch * s->nb + k]);

		g2[k] = den > 0 ? num / den : 0;
		if (g2[k] > 1)
			g2[k] = 1;	/* rounding: |sum XF*|^2 <= sum|X|^2 sum|F|^2 */
	}
	return 0;
}

int spec_get_noise_floor(const struct spec *s, size_t ch, int frf, double *floor)
{
	int rc = check(s, ch, frf);
	double a;

	if (rc < 0)
		return rc;
	a = s->dt * sqrt(s->noise[ch] / (double)s->count * s->sumw2_resp);
	for (size_t k = 0; k < s->nb; k++) {
		floor[k] = a;
		if (frf) {
			double f2 = s->sxx[(size_t)s->p.force_ch * s->nb + k] / (double)s->count;

			floor[k] = f2 > 0 ? a / sqrt(f2) : INFINITY;
		}
	}
	return 0;
}

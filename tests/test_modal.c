/*
 * test_modal.c - the modal estimator (LSCF) against spectra built in
 * closed form from known poles and residues: the spectrum of a sampled sum
 * of damped exponentials, X(f) = sum_r A_r / (1 - z_r w) + conj, with
 * w = exp(-j 2 pi f dt) and z_r = exp(lambda_r dt). Fitted at the model's
 * own order, the poles come back to 1e-6 relative; with noise, the
 * stabilised modes are exactly the true ones, a close pair 0.5 % apart
 * with different shapes included.
 */
#include "harness.h"

#include "modal.h"

#include <complex.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#define FS 25600.0
#define NL 16384		/* lines of 0..fs */
#define NM 4

static const double freq[NM] = { 400, 1200, 1206, 3000 };	/* a pair 0.5 % apart */
static const double zeta[NM] = { 0.002, 0.01, 0.012, 0.05 };
static const double complex res[2][NM] = {
	{ 1.0, 0.8 * I, 0.5, 2.0 },
	{ 0.7, -0.6, 0.9 * I, 0.3 },	/* the pair's shapes differ between channels */
};

static double complex lambda_of(int r)
{
	double w = 2 * M_PI * freq[r];

	return -zeta[r] * w + I * w * sqrt(1 - zeta[r] * zeta[r]);
}

/* The two channels' spectra on lines 100..5000 Hz into h, f; noise: relative to each line's RMS. */
static size_t build(double complex *h[2], double *f, double noise)
{
	uint64_t s = 0x9E3779B97F4A7C15ULL;
	size_t nf = 0;

	for (size_t k = 0; k < NL / 2; k++) {
		double fk = k * FS / NL;
		double complex w = cexp(-I * 2 * M_PI * fk / FS);

		if (fk < 100 || fk > 5000)
			continue;
		f[nf] = fk;
		for (int o = 0; o < 2; o++) {
			double complex x = 0;

			for (int r = 0; r < NM; r++) {
				double complex z = cexp(lambda_of(r) / FS);

				x += res[o][r] / (1 - z * w) + conj(res[o][r]) / (1 - conj(z) * w);
			}
			if (noise > 0) {	/* xorshift, uniform +-1 on each part */
				double u[2];

				for (int i = 0; i < 2; i++) {
					s ^= s << 13, s ^= s >> 7, s ^= s << 17;
					u[i] = (double)(s >> 11) / 4503599627370496.0 - 1.0;
				}
				x += noise * (u[0] + I * u[1]);
			}
			h[o][nf] = x;
		}
		nf++;
	}
	return nf;
}

static void test_closed_form_exact_order(void **state)
{
	double complex *h[2] = { malloc(sizeof(double complex) * NL), malloc(sizeof(double complex) * NL) };
	double *f = malloc(sizeof(double) * NL);
	struct modal_pole p[2 * NM];
	struct modal_data d = { .h = (const double complex *const *)h, .nch = 2, .dt = 1 / FS, .f_hz = f };
	int n;

	(void)state;
	d.nf = build(h, f, 0);
	n = modal_lscf(&d, 2 * NM, p, 2 * NM);
	assert_int_equal(n, NM);
	for (int r = 0; r < NM; r++) {
		double err = cabs(p[r].lambda - lambda_of(r)) / cabs(lambda_of(r));

		if (!(err < 1e-6))
			fail_msg("pole %d (%.1f Hz): relative error %.3g (fit %.6f Hz, zeta %.6f)", r, freq[r], err,
				 p[r].freq_hz, p[r].zeta);
		assert_true(fabs(p[r].freq_hz - freq[r]) < 1e-6 * freq[r]);
		assert_true(fabs(p[r].zeta - zeta[r]) < 1e-6);	/* |dzeta| <= |dlambda| / |lambda| */
	}
	assert_int_equal(modal_lscf(&d, 3, p, 2 * NM), -EINVAL);	/* an odd order */
	free(h[0]), free(h[1]), free(f);
}

static void test_stabilised_modes_with_noise(void **state)
{
	double complex *h[2] = { malloc(sizeof(double complex) * NL), malloc(sizeof(double complex) * NL) };
	double *f = malloc(sizeof(double) * NL);
	struct modal_pole m[32];
	struct modal_data d = { .h = (const double complex *const *)h, .nch = 2, .dt = 1 / FS, .f_hz = f };
	int n;

	(void)state;
	d.nf = build(h, f, 1e-3);
	n = modal_modes(&d, 40, m, 32, NULL);
	for (int i = 0; i < n; i++)
		printf("    mode %d: %.3f Hz, zeta %.5f, stable over %d orders\n", i + 1, m[i].freq_hz, m[i].zeta,
		       m[i].stable);
	assert_int_equal(n, NM);
	for (int r = 0; r < NM; r++) {
		if (fabs(m[r].freq_hz - freq[r]) > 0.001 * freq[r] || fabs(m[r].zeta - zeta[r]) > 0.1 * zeta[r])
			fail_msg("mode %d: %.3f Hz zeta %.5f, truth %.1f Hz zeta %.4f", r, m[r].freq_hz, m[r].zeta,
				 freq[r], zeta[r]);
	}
	free(h[0]), free(h[1]), free(f);
}

/* An FRF-like pair of channels in the s domain: sum_r A / (j omega - lambda) + conj, on 100..5000 Hz. */
static size_t build_frf(double complex *h[2], double *f)
{
	size_t nf = 0;

	for (double fk = 100; fk <= 5000; fk += 1.0, nf++) {
		double complex jw = I * 2 * M_PI * fk;

		f[nf] = fk;
		for (int o = 0; o < 2; o++) {
			h[o][nf] = 0;
			for (int r = 0; r < NM; r++)
				h[o][nf] += res[o][r] / (jw - lambda_of(r)) + conj(res[o][r]) / (jw - conj(lambda_of(r)));
		}
	}
	return nf;
}

/*
 * Shapes: held at the true poles, the least-squares residues of a closed-form
 * FRF come back to 1e-9 and the fit is perfect; from the poles the
 * stabilisation finds (dt = 1 / (2 f_max)), every residue within 2 % and
 * the fit better than 99.9 % on both channels.
 */
static void test_shapes(void **state)
{
	double complex *h[2] = { malloc(sizeof(double complex) * 8000), malloc(sizeof(double complex) * 8000) };
	double *f = malloc(sizeof(double) * 8000), fit[2];
	struct modal_pole truth[NM], m[32];
	double complex shapes[32 * 2];
	struct modal_data d = { .h = (const double complex *const *)h, .nch = 2, .dt = 1 / (2 * 5000.0),
				.f_hz = f };
	int n;

	(void)state;
	d.nf = build_frf(h, f);
	for (int r = 0; r < NM; r++)
		truth[r] = (struct modal_pole){ .lambda = lambda_of(r), .freq_hz = freq[r], .zeta = zeta[r] };
	assert_int_equal(modal_shapes(&d, truth, NM, shapes, fit), 0);
	for (int r = 0; r < NM; r++)
		for (int o = 0; o < 2; o++)
			assert_true(cabs(shapes[r * 2 + o] - res[o][r]) < 1e-9 * cabs(res[o][r]));
	assert_true(fit[0] > 1 - 1e-12 && fit[1] > 1 - 1e-12);

	n = modal_modes(&d, 40, m, 32, NULL);
	assert_int_equal(n, NM);
	assert_int_equal(modal_shapes(&d, m, (size_t)n, shapes, fit), 0);
	for (int r = 0; r < NM; r++) {
		assert_true(fabs(m[r].freq_hz - freq[r]) < 0.001 * freq[r]);
		for (int o = 0; o < 2; o++)
			if (!(cabs(shapes[r * 2 + o] - res[o][r]) < 0.02 * cabs(res[o][r])))
				fail_msg("mode %d channel %d: residue %.4f%+.4fj, truth %.4f%+.4fj", r, o,
					 creal(shapes[r * 2 + o]), cimag(shapes[r * 2 + o]), creal(res[o][r]),
					 cimag(res[o][r]));
	}
	printf("    fit %.6f, %.6f\n", fit[0], fit[1]);
	assert_true(fit[0] > 0.999 && fit[1] > 0.999);
	free(h[0]), free(h[1]), free(f);
}

/*
 * Measured data: the H1 of ../shared/realdata/pyfrf-5hits that scipy
 * computed (reference_H1_rect_1Hz.csv, 1 Hz lines), fitted from 100 Hz to
 * 5 kHz with dt = 1 / (2 x 5 kHz), the band mapped onto the whole circle as
 * pyEMA does, at orders up to 80, then refined (modal_refine): the close
 * pair at 3669 and 3689 Hz comes out as two modes, and 810, 900, 2640 and
 * 4128 Hz too, each within 0.3 % of the reference's zero-padded peaks and
 * with a damping ratio.
 */
static void test_measured_h1(void **state)
{
	static const double want[] = { 810.3, 899.9, 2640.3, 3668.9, 3689.5, 4127.6 };
	const char *path = SHARED_DIR "/realdata/pyfrf-5hits/reference_H1_rect_1Hz.csv";
	static double f[8000];
	static double complex h[8000];
	const double complex *hs[1] = { h };
	struct modal_data d = { .h = hs, .nch = 1, .f_hz = f, .dt = 1.0 / (2 * 5000) };
	struct modal_pole m[64];
	char line[256];
	FILE *in;
	int n;

	(void)state;
	if ((in = fopen(path, "r")) == NULL) {
		printf("    %s absent: skipped\n", path);
		skip();
	}
	while (fgets(line, sizeof(line), in) && d.nf < 8000) {
		double fr, re, im, coh;

		if (sscanf(line, "%lf,%lf,%lf,%lf", &fr, &re, &im, &coh) == 4 && fr >= 100 && fr <= 5000) {
			f[d.nf] = fr;
			h[d.nf++] = re + I * im;
		}
	}
	fclose(in);
	assert_int_equal(d.nf, 4901);
	n = modal_modes(&d, 80, m, 64, NULL);
	n = modal_refine(&d, m, (size_t)n);
	assert_true(n > 0);
	for (int i = 0; i < n; i++)
		printf("    mode %d: %.2f Hz, zeta %.5f, stable over %d orders\n", i + 1, m[i].freq_hz, m[i].zeta,
		       m[i].stable);
	for (size_t w = 0; w < sizeof(want) / sizeof(want[0]); w++) {
		int found = 0;

		for (int i = 0; i < n; i++)
			if (fabs(m[i].freq_hz - want[w]) < 0.003 * want[w] && m[i].zeta > 0 && m[i].zeta < 0.01)
				found++;
		if (found != 1)
			fail_msg("the measured mode at %.1f Hz: %d fitted modes within 0.3 %%", want[w], found);
	}
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_closed_form_exact_order),
		cmocka_unit_test(test_stabilised_modes_with_noise),
		cmocka_unit_test(test_shapes),
		cmocka_unit_test(test_measured_h1),
	};

	return cmocka_run_group_tests_name("modal", tests, NULL, NULL);
}

/*
 * test_spec.c - spectra and FRFs against a direct DFT computed here, and
 * the H1/H2/coherence identities of a known linear system.
 */
#include "harness.h"

#include "spec.h"
#include "win.h"

#include <complex.h>
#include <errno.h>
#include <stdlib.h>
#include <string.h>

static uint64_t rs = 88172645463325252ULL;

static double urand(void)
{
	rs ^= rs << 13;
	rs ^= rs >> 7;
	rs ^= rs << 17;
	return (double)(rs >> 11) / 9007199254740992.0;
}

static double grand(void)
{
	return sqrt(-2 * log(urand() + 1e-300)) * cos(2 * M_PI * urand());
}

/* X_k = dt sum_n w[n] x[n] e^{-j 2 pi k n / N}, straight from the definition. */
static double complex dft_bin(const float *x, const double *w, size_t n, size_t k, double dt)
{
	double complex acc = 0;

	for (size_t i = 0; i < n; i++)
		acc += w[i] * x[i] * cexp(-2 * M_PI * I * (double)(k * i % n) / (double)n);
	return acc * dt;
}

static void test_spec_rejects_bad_params(void **s)
{
	struct spec *sp = NULL;
	struct spec_params p = { .nfft = 256, .rate = 1000, .nch = 1, .force_ch = -1 };

	(void)s;
	p.nfft = 255;
	assert_int_equal(spec_create(&sp, &p), -EINVAL);	/* odd length */
	p.nfft = 32;
	assert_int_equal(spec_create(&sp, &p), -EINVAL);	/* too short */
	p.nfft = 256;
	p.rate = 0;
	assert_int_equal(spec_create(&sp, &p), -EINVAL);	/* no rate */
	p.rate = 1000;
	p.force_ch = 1;
	assert_int_equal(spec_create(&sp, &p), -EINVAL);	/* force channel out of range */
	p.force_ch = -1;
	p.window = SPEC_WIN_EXP;
	p.exp_end = 0;
	assert_int_equal(spec_create(&sp, &p), -EINVAL);	/* exponential to zero */
	p.pre = 256;
	assert_int_equal(spec_create(&sp, &p), -EINVAL);	/* pretrigger >= block */
	assert_null(sp);
	spec_destroy(NULL);
}

/* Averaged amplitude with an exponential window, vs the direct DFT. */
static void test_spec_amplitude_matches_direct_dft(void **s)
{
	enum { N = 256, R = 3 };
	const double fs = 2000, dt = 1 / fs, end = 0.05;
	const size_t pre = 20;
	struct spec_params p = { .nfft = N, .rate = fs, .nch = 2, .force_ch = -1, .pre = pre,
				 .window = SPEC_WIN_EXP, .exp_end = end };
	static float rec[R][2 * N];
	double w[N], a[N / 2 + 1], sum2[N / 2 + 1] = { 0 }, rate;
	struct spec *sp;

	(void)s;
	assert_int_equal(spec_create(&sp, &p), 0);
	assert_int_equal(spec_get_bins(sp), N / 2 + 1);
	assert_near(spec_get_df(sp), fs / N, 1e-12);
	/* the window the definition asks for, computed here */
	rate = -log(end) * fs / (double)(N - 1 - pre);
	assert_near(spec_get_decay_rate(sp), rate, 1e-9);
	for (size_t i = 0; i < N; i++)
		w[i] = i <= pre ? 1.0 : exp(-rate * (double)(i - pre) * dt);
	assert_near(w[N - 1], end, 1e-12);
	for (int r = 0; r < R; r++) {
		for (size_t i = 0; i < 2 * N; i++)
			rec[r][i] = (float)grand();
		spec_add(sp, rec[r]);
		for (size_t k = 0; k <= N / 2; k++) {
			double complex x = dft_bin(rec[r] + N, w, N, k, dt);	/* channel 1 */

			sum2[k] += creal(x) * creal(x) + cimag(x) * cimag(x);
		}
	}
	assert_int_equal(spec_get_count(sp), R);
	assert_int_equal(spec_get_amplitude(sp, 1, a), 0);
	for (size_t k = 0; k <= N / 2; k++)
		assert_near(a[k], sqrt(sum2[k] / R), 1e-12 * (1 + a[k]));
	assert_int_equal(spec_get_amplitude(sp, 2, a), -EINVAL);	/* no such channel */
	assert_int_equal(spec_get_h1(sp, 1, NULL), -ENOTSUP);		/* no force channel */
	spec_reset(sp);
	assert_int_equal(spec_get_amplitude(sp, 0, a), -ENODATA);
	spec_destroy(sp);
}

/*
 * x = h (*) f, circularly: then X = H F in every bin, so H1 = H2 = DFT(h)
 * exactly and the coherence is 1 (rectangular windows, force window wider
 * than the record).
 */
static void test_spec_frf_of_known_system(void **s)
{
	enum { N = 512, R = 4 };
	const double fs = 4096;
	struct spec_params p = { .nfft = N, .rate = fs, .nch = 2, .force_ch = 0, .pre = 0,
				 .window = SPEC_WIN_RECT, .force_window = 2.0 * N / fs };
	static float rec[2 * N];
	static double h[N];
	double complex h1[N / 2 + 1], h2[N / 2 + 1];
	double g2[N / 2 + 1];
	struct spec *sp;

	(void)s;
	for (size_t i = 0; i < N; i++) {
		h[i] = exp(-(double)i / 30.0) * sin(2 * M_PI * 0.07 * (double)i);
	}
	assert_int_equal(spec_create(&sp, &p), 0);
	for (int r = 0; r < R; r++) {
		for (size_t i = 0; i < N; i++)
			rec[i] = (float)grand();
		for (size_t i = 0; i < N; i++) {
			double acc = 0;

			for (size_t j = 0; j < N; j++)
				acc += h[j] * rec[(i + N - j) % N];
			rec[N + i] = (float)acc;
		}
		spec_add(sp, rec);
	}
	assert_int_equal(spec_get_h1(sp, 1, h1), 0);
	assert_int_equal(spec_get_h2(sp, 1, h2), 0);
	assert_int_equal(spec_get_coherence(sp, 1, g2), 0);
	assert_int_equal(spec_get_h1(sp, 0, h2), -EINVAL);	/* the force has no FRF */
	for (size_t k = 1; k < N / 2; k++) {
		double complex ref = 0;

		for (size_t i = 0; i < N; i++)
			ref += h[i] * cexp(-2 * M_PI * I * (double)(k * i % N) / N);
		/* float records: agreement to float precision relative to the peak */
		assert_near(cabs(h1[k] - ref), 0, 2e-4);
		assert_near(cabs(h2[k] - ref), 0, 2e-4);
		assert_near(g2[k], 1.0, 1e-6);
	}
	spec_destroy(sp);
}

/*
 * spec_undo takes back exactly what came after spec_mark: the sums of
 * records A and B then undo equal the sums of A alone, computed by a second
 * spec, bit for bit (H1, coherence, amplitude, count); undo without a mark
 * is -ENOENT.
 */
static void test_spec_mark_undo(void **s)
{
	enum { N = 256 };
	struct spec_params p = { .nfft = N, .rate = 2048, .nch = 2, .force_ch = 0, .pre = 8,
				 .window = SPEC_WIN_EXP, .exp_end = 0.1, .force_window = 0.02 };
	static float a[2 * N], b[2 * N];
	double complex h[N / 2 + 1], ref_h[N / 2 + 1];
	double g[N / 2 + 1], ref_g[N / 2 + 1], m[N / 2 + 1], ref_m[N / 2 + 1];
	struct spec *sp, *ref;

	(void)s;
	for (size_t i = 0; i < 2 * N; i++) {
		a[i] = (float)grand();
		b[i] = (float)(3.0 * grand());
	}
	assert_int_equal(spec_create(&sp, &p), 0);
	assert_int_equal(spec_create(&ref, &p), 0);
	assert_int_equal(spec_undo(sp), -ENOENT);
	spec_add(ref, a);
	spec_mark(sp);
	spec_add(sp, a);
	spec_mark(sp);			/* before B */
	spec_add(sp, b);
	assert_int_equal(spec_get_count(sp), 2);
	assert_int_equal(spec_undo(sp), 0);
	assert_int_equal(spec_undo(sp), -ENOENT);	/* one level */
	assert_int_equal(spec_get_count(sp), 1);
	assert_int_equal(spec_get_h1(sp, 1, h), 0);
	assert_int_equal(spec_get_h1(ref, 1, ref_h), 0);
	assert_int_equal(spec_get_coherence(sp, 1, g), 0);
	assert_int_equal(spec_get_coherence(ref, 1, ref_g), 0);
	assert_int_equal(spec_get_amplitude(sp, 1, m), 0);
	assert_int_equal(spec_get_amplitude(ref, 1, ref_m), 0);
	assert_memory_equal(h, ref_h, sizeof(h));
	assert_memory_equal(g, ref_g, sizeof(g));
	assert_memory_equal(m, ref_m, sizeof(m));
	spec_destroy(sp);
	spec_destroy(ref);
}

/* With noise on the response: |H1| <= |H2| and 0 <= coherence < 1. */
static void test_spec_noise_lowers_coherence(void **s)
{
	enum { N = 256, R = 8 };
	struct spec_params p = { .nfft = N, .rate = 1024, .nch = 2, .force_ch = 0,
				 .window = SPEC_WIN_RECT, .force_window = 1.0 };
	static float rec[2 * N];
	double complex h1[N / 2 + 1], h2[N / 2 + 1];
	double g2[N / 2 + 1], mean = 0;
	struct spec *sp;

	(void)s;
	assert_int_equal(spec_create(&sp, &p), 0);
	for (int r = 0; r < R; r++) {
		for (size_t i = 0; i < N; i++)
			rec[i] = (float)grand();
		for (size_t i = 0; i < N; i++)
			rec[N + i] = (float)(0.5 * rec[i] + 0.5 * rec[(i + N - 1) % N] + 0.5 * grand());
		spec_add(sp, rec);
	}
	spec_get_h1(sp, 1, h1);
	spec_get_h2(sp, 1, h2);
	spec_get_coherence(sp, 1, g2);
	for (size_t k = 1; k < N / 2; k++) {
		assert_true(cabs(h1[k]) <= cabs(h2[k]) * (1 + 1e-12));
		assert_true(g2[k] >= 0 && g2[k] < 1);
		/* the identity gamma^2 = H1 / H2 */
		assert_near(g2[k], cabs(h1[k]) / cabs(h2[k]), 1e-9);
		mean += g2[k];
	}
	mean /= N / 2 - 1;
	assert_true(mean > 0.3 && mean < 0.95);
	spec_destroy(sp);
}

/* Noise floor of white noise of known variance: dt sigma sqrt(sum w^2). */
static void test_spec_noise_floor(void **s)
{
	enum { N = 8192, R = 6 };
	const double fs = 8192, sigma = 0.3, end = 0.1;
	struct spec_params p = { .nfft = N, .rate = fs, .nch = 1, .force_ch = -1, .pre = 400,
				 .window = SPEC_WIN_EXP, .exp_end = end };
	static float rec[N];
	static double w[N], fl[N / 2 + 1];
	double sumw2 = 0, rate;
	struct spec *sp;

	(void)s;
	rate = win_exp_rate(N, 400, end, fs);
	win_exp(w, N, 400, rate, fs);
	for (size_t i = 0; i < N; i++)
		sumw2 += w[i] * w[i];
	assert_int_equal(spec_create(&sp, &p), 0);
	for (int r = 0; r < R; r++) {
		for (size_t i = 0; i < N; i++)
			rec[i] = (float)(sigma * grand());
		spec_add(sp, rec);
	}
	assert_int_equal(spec_get_noise_floor(sp, 0, 0, fl), 0);
	/* the floor takes the quieter of two variance estimates: within 10 % */
	assert_near(fl[10] / (sigma * sqrt(sumw2) / fs), 1.0, 0.10);
	spec_destroy(sp);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_spec_rejects_bad_params),
		cmocka_unit_test(test_spec_amplitude_matches_direct_dft),
		cmocka_unit_test(test_spec_frf_of_known_system),
		cmocka_unit_test(test_spec_noise_lowers_coherence),
		cmocka_unit_test(test_spec_noise_floor),
		cmocka_unit_test(test_spec_mark_undo),
	};

	return cmocka_run_group_tests_name("spec", tests, NULL, NULL);
}

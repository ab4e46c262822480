/*
 * test_qcsub.c - the subspace test's half-band decimator and its order:
 * a tone in the pass band comes out as the same tone sampled at half the
 * rate, one in the stop band (which would alias onto the modes) is gone,
 * the ends are held, and the predictor spans 2.5 ms. The test itself is
 * exercised through qc_second_impact in test_qc.
 */
#include "harness.h"

#include "qcsub.h"

#include <stdlib.h>

#define N 8192

static float x[N], y[N / 2], tmp[N / 2];

/* The largest |y[j] - a sin(2 pi f (2 j) / fs)| over j in [lo, hi). */
static double tone_error(double a, double f, double fs, size_t lo, size_t hi)
{
	double worst = 0;

	for (size_t j = lo; j < hi; j++) {
		double d = fabs(y[j] - a * sin(2 * M_PI * f * (double)(2 * j) / fs));

		worst = d > worst ? d : worst;
	}
	return worst;
}

/* A tone at a tenth of the rate passes, both filters; the returned count is n / 2. */
static void test_pass_band(void **s)
{
	const double fs = 51200, f = 5120;

	(void)s;
	for (size_t k = 0; k < N; k++)
		x[k] = (float)sin(2 * M_PI * f * (double)k / fs);
	assert_int_equal(qcsub_decimate(x, N, y, tmp, QCSUB_HALFBAND), N / 2);
	/* a Blackman window's side lobes are 74 dB down (2e-4): so is the ripple */
	assert_true(tone_error(1, f, fs, QCSUB_HALFBAND, N / 2 - QCSUB_HALFBAND) < 2e-4);
	assert_int_equal(qcsub_decimate(x, N, y, tmp, QCSUB_HALFBAND_EARLY), N / 2);
	assert_true(tone_error(1, f, fs, QCSUB_HALFBAND, N / 2 - QCSUB_HALFBAND) < 2e-4);
}

/*
 * A tone at 0.4 of the rate, which halving would fold onto 0.1: the long
 * filter takes it down by the window's 74 dB (2e-4); a constant stays
 * itself to the ends (they are held, not zero-padded).
 */
static void test_stop_band_and_ends(void **s)
{
	const double fs = 51200, f = 0.4 * fs;
	double worst = 0;

	(void)s;
	for (size_t k = 0; k < N; k++)
		x[k] = (float)sin(2 * M_PI * f * (double)k / fs);
	qcsub_decimate(x, N, y, tmp, QCSUB_HALFBAND);
	for (size_t j = QCSUB_HALFBAND; j < N / 2 - QCSUB_HALFBAND; j++)
		worst = fabs(y[j]) > worst ? fabs(y[j]) : worst;
	assert_true(worst < 2e-4);
	for (size_t k = 0; k < N; k++)
		x[k] = 3.25f;
	qcsub_decimate(x, N, y, tmp, QCSUB_HALFBAND);
	for (size_t j = 0; j < N / 2; j++)
		assert_near(y[j], 3.25, 1e-5);
}

/* The order is the span times the rate, within 8 and QCSUB_ORDER. */
static void test_order(void **s)
{
	(void)s;
	assert_int_equal(qcsub_order(12800), 32);
	assert_int_equal(qcsub_order(16000), 40);
	assert_int_equal(qcsub_order(1000), 8);
	assert_int_equal(qcsub_order(1e6), QCSUB_ORDER);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_pass_band),
		cmocka_unit_test(test_stop_band_and_ends),
		cmocka_unit_test(test_order),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}

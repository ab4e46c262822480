/*
 * test_peaks.c - peak finder on analytic spectra: single and coupled modes
 * of known frequency and damping, window correction, noise rejection.
 */
#include "harness.h"

#include "peaks.h"

#include <complex.h>
#include <errno.h>
#include <stdlib.h>

#define NB 8193

static double mag[NB], flo[NB];

/* Accelerance of modes (f [Hz], zeta, residue) at frequency f. */
static double complex accel(double f, const double *fm, const double *z, const double *res, int nm)
{
	double w = 2 * M_PI * f;
	double complex h = 0;

	for (int m = 0; m < nm; m++) {
		double w0 = 2 * M_PI * fm[m];

		h += -w * w * res[m] / (w0 * w0 - w * w + 2 * I * z[m] * w0 * w);
	}
	return h;
}

static void fill(double df, const double *fm, const double *z, const double *res, int nm)
{
	for (int k = 0; k < NB; k++)
		mag[k] = cabs(accel(k * df, fm, z, res, nm));
}

static void test_peaks_rejects_bad_params(void **s)
{
	struct peaks_item out[4];
	struct peaks_params p = { .df = 1, .fmin = 10, .fmax = 100, .prominence_db = 6 };

	(void)s;
	p.df = 0;
	assert_int_equal(peaks_find(mag, NULL, NB, &p, out, 4), -EINVAL);	/* no bin spacing */
	p.df = 1;
	p.prominence_db = 0;
	assert_int_equal(peaks_find(mag, NULL, NB, &p, out, 4), -EINVAL);	/* no prominence */
	p.prominence_db = 6;
	p.fmax = 5;
	assert_int_equal(peaks_find(mag, NULL, NB, &p, out, 4), -EINVAL);	/* empty band */
	assert_int_equal(peaks_find(mag, NULL, 2, &p, out, 4), -EINVAL);	/* too few bins */
}

/* One mode between bins: frequency to a small fraction of a bin, zeta to 2 %. */
static void test_peaks_single_mode(void **s)
{
	const double df = 1.5625, f0 = 1262.37, z0 = 0.004, r = 1;
	struct peaks_item out[8];
	struct peaks_params p = { .df = df, .fmin = 100, .fmax = 5000, .prominence_db = 6 };
	int n;

	(void)s;
	fill(df, &f0, &z0, &r, 1);
	n = peaks_find(mag, NULL, NB, &p, out, 8);
	assert_int_equal(n, 1);
	assert_int_equal(out[0].kind, PEAKS_PEAK);
	assert_near(out[0].frequency, f0, 0.1 * df);
	assert_near(out[0].damping, z0, 0.02 * z0);
	assert_near(out[0].level_db, 20 * log10(cabs(accel(f0, &f0, &z0, &r, 1))), 0.1);
}

/*
 * The exponential window adds a/omega to the apparent damping: a spectrum
 * with zeta + a/omega, corrected with decay_rate a, gives zeta back.
 */
static void test_peaks_window_correction(void **s)
{
	const double df = 1.5625, f0 = 2317, z0 = 0.002, a = 7.2, r = 1;
	const double zapp = z0 + a / (2 * M_PI * f0);
	struct peaks_item out[8];
	struct peaks_params p = { .df = df, .fmin = 100, .fmax = 5000, .prominence_db = 6,
				  .decay_rate = a };

	(void)s;
	fill(df, &f0, &zapp, &r, 1);
	assert_int_equal(peaks_find(mag, NULL, NB, &p, out, 8), 1);
	assert_near(out[0].damping, z0, 0.03 * z0);
}

/* Two modes of the same sign: an antiresonance between them, where |H| is least. */
static void test_peaks_antiresonance(void **s)
{
	const double df = 1.0, fm[2] = { 1000, 1600 }, z[2] = { 0.01, 0.01 }, res[2] = { 1, 1 };
	struct peaks_item out[8];
	struct peaks_params p = { .df = df, .fmin = 100, .fmax = 4000, .prominence_db = 6 };
	double best = INFINITY, fa = 0, top1 = 0, top2 = 0, f1 = 0, f2 = 0;
	int n;

	(void)s;
	fill(df, fm, z, res, 2);
	/* brute force on a 0.01 Hz grid: the true extremes of |H| */
	for (double f = 900; f < 1700; f += 0.01) {
		double v = cabs(accel(f, fm, z, res, 2));

		if (f > 1001 && f < 1599 && v < best) {
			best = v;
			fa = f;
		}
		if (f < 1300 && v > top1) {
			top1 = v;
			f1 = f;
		}
		if (f > 1300 && v > top2) {
			top2 = v;
			f2 = f;
		}
	}
	n = peaks_find(mag, NULL, NB, &p, out, 8);
	assert_int_equal(n, 3);
	assert_int_equal(out[0].kind, PEAKS_PEAK);
	assert_int_equal(out[1].kind, PEAKS_ANTI);
	assert_int_equal(out[2].kind, PEAKS_PEAK);
	assert_near(out[0].frequency, f1, 0.1 * df);
	assert_near(out[2].frequency, f2, 0.1 * df);
	assert_near(out[1].frequency, fa, 0.5 * df);
	assert_true(isnan(out[1].damping));
}

/* A peak narrower than the resolution has no damping estimate. */
static void test_peaks_unresolved_damping(void **s)
{
	const double df = 4.0, f0 = 1500.5, z0 = 0.0002, r = 1;
	struct peaks_item out[8];
	struct peaks_params p = { .df = df, .fmin = 100, .fmax = 5000, .prominence_db = 6 };

	(void)s;
	fill(df, &f0, &z0, &r, 1);
	assert_int_equal(peaks_find(mag, NULL, NB, &p, out, 8), 1);
	assert_near(out[0].frequency, f0, df);
	assert_true(isnan(out[0].damping));
}

/*
 * Averaged noise (Rayleigh-like, 4 averages) gives many local maxima with
 * prominence > 6 dB; with its floor given, none of them is listed, while a
 * real mode 40 dB above the floor still is.
 */
static void test_peaks_noise_rejected(void **s)
{
	const double df = 1.0, f0 = 2000.3, z0 = 0.005, r = 1e-3;
	struct peaks_item out[512];
	struct peaks_params p = { .df = df, .fmin = 100, .fmax = 5000, .prominence_db = 6 };
	uint64_t st = 12345;
	int n, bumps;

	(void)s;
	for (int k = 0; k < NB; k++) {
		double pw = 0;

		for (int a = 0; a < 4; a++) {
			st = st * 6364136223846793005ULL + 1442695040888963407ULL;
			double u = ((st >> 11) + 1) / 9007199254740993.0;

			pw += -log(u);	/* exponential power of one average */
		}
		mag[k] = sqrt(pw / 4) * 1e-3;
		flo[k] = 1e-3;
	}
	bumps = peaks_find(mag, NULL, NB, &p, out, 512);
	assert_true(bumps > 20);			/* without a floor: noise bumps */
	assert_int_equal(peaks_find(mag, flo, NB, &p, out, 512), 0);
	for (int k = 0; k < NB; k++)			/* add a mode, 40 dB over the floor */
		mag[k] += 0.1 * cabs(accel(k * df, &f0, &z0, &r, 1)) / cabs(accel(f0, &f0, &z0, &r, 1));
	n = peaks_find(mag, flo, NB, &p, out, 512);
	assert_int_equal(n, 1);
	assert_near(out[0].frequency, f0, df);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_peaks_rejects_bad_params),
		cmocka_unit_test(test_peaks_single_mode),
		cmocka_unit_test(test_peaks_window_correction),
		cmocka_unit_test(test_peaks_antiresonance),
		cmocka_unit_test(test_peaks_unresolved_damping),
		cmocka_unit_test(test_peaks_noise_rejected),
	};

	return cmocka_run_group_tests_name("peaks", tests, NULL, NULL);
}

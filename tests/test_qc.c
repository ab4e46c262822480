/*
 * test_qc.c - hit quality checks: overload, flat tops, second force pulses,
 * Levinson against a closed form, and LPC double-hit detection from a
 * response alone over a grid of delays, amplitudes and noise levels.
 */
#include "harness.h"

#include "qc.h"

#include <sndfile.h>
#include <stdio.h>
#include <stdlib.h>

#define FS 25600.0
#define N 16384

static float x[N];
static double *work;	/* [qc_lpc_work_size(N)] */
static uint64_t rs = 0x2545F4914F6CDD1DULL;

static double grand(void)
{
	double u1, u2;

	rs ^= rs >> 12; rs ^= rs << 25; rs ^= rs >> 27;
	u1 = ((rs * 2685821657736338717ULL) >> 11) / 9007199254740992.0 + 1e-300;
	rs ^= rs >> 12; rs ^= rs << 25; rs ^= rs >> 27;
	u2 = ((rs * 2685821657736338717ULL) >> 11) / 9007199254740992.0;
	return sqrt(-2 * log(u1)) * cos(2 * M_PI * u2);
}

static void test_overload(void **s)
{
	float pk;

	(void)s;
	for (int k = 0; k < N; k++)
		x[k] = (float)(0.995 * 100 * sin(2 * M_PI * 1000 * k / FS));
	assert_true(qc_overload(x, N, 100, &pk));		/* 99.5 % of full scale */
	assert_near(pk, 99.5, 0.01);				/* the peak comes back */
	for (int k = 0; k < N; k++)
		x[k] *= 0.9f;
	assert_false(qc_overload(x, N, 100, &pk));		/* 90 %: fine */
	for (int k = 0; k < N; k++)			/* clipped at 60 % ahead of the ADC */
		x[k] = x[k] > 60 ? 60 : x[k] < -60 ? -60 : x[k];
	assert_true(qc_overload(x, N, 100, &pk));
	for (int k = 0; k < N; k++)
		x[k] = (float)(50 * sin(2 * M_PI * 1000 * k / FS));
	x[200] = x[201] = 55;				/* only 2 at the extreme */
	assert_false(qc_overload(x, N, 100, &pk));
	for (int k = 0; k < N; k++)
		x[k] = 0.01f * (float)(k % 3 == 0);	/* flat but tiny: quantised noise */
	assert_false(qc_overload(x, N, 100, &pk));
}

static void pulse(float *f, int k0, double width_s, double amp)
{
	for (int k = k0; k < N && (k - k0) / FS <= width_s; k++)
		f[k] += (float)(amp * sin(M_PI * (k - k0) / FS / width_s));
}

static void test_double_force(void **s)
{
	const int trig = 128;

	(void)s;
	for (int k = 0; k < N; k++)
		x[k] = (float)(0.5 * grand());
	pulse(x, trig, 0.0004, 1000);
	assert_true(qc_double_force(x, N, trig, FS) < 0.01);		/* one clean pulse */
	pulse(x, trig + (int)(0.006 * FS), 0.0004, 500);
	assert_near(qc_double_force(x, N, trig, FS), 0.5, 0.02);	/* second at half */
	for (int k = 0; k < N; k++)
		x[k] = 0;
	pulse(x, trig, 0.0004, 1000);
	pulse(x, trig + (int)(0.2 * FS), 0.0004, 150);			/* late, small */
	assert_near(qc_double_force(x, N, trig, FS), 0.15, 0.01);
}

/* AR(1) with coefficient rho: r[k] = rho^k, predictor a = [1, -rho, 0, ...]. */
static void test_levinson_ar1(void **s)
{
	double r[QC_LPC_ORDER + 1], a[QC_LPC_ORDER + 1];

	(void)s;
	for (int k = 0; k <= QC_LPC_ORDER; k++)
		r[k] = pow(0.8, k);
	assert_int_equal(qc_levinson(r, a, 4), 0);
	assert_near(a[0], 1, 1e-12);
	assert_near(a[1], -0.8, 1e-12);
	assert_near(a[2], 0, 1e-12);
	assert_near(a[4], 0, 1e-12);
	r[0] = 0;
	assert_true(qc_levinson(r, a, 4) < 0);	/* silence */
}

/*
 * A wheel-like response: 8 modes between 400 and 4700 Hz, driven by one or
 * two impulses, with white noise relative to the first spike's peak.
 */
static void response(int trig, double delay_s, double amp2, double noise)
{
	static const double f[8] = { 392, 1150, 1262, 1805, 2180, 2317, 2922, 4662 };
	static const double z[8] = { 0.006, 0.004, 0.004, 0.003, 0.003, 0.003, 0.0025, 0.002 };
	static const double r[8] = { 1, -0.7, 1, 0.9, 0.6, 0.8, 0.7, 0.6 };
	int k2 = trig + (int)(delay_s * FS);

	for (int k = 0; k < N; k++) {
		double v = noise * grand();

		for (int m = 0; m < 8; m++) {
			double w = 2 * M_PI * f[m], sg = z[m] * w;

			if (k >= trig)
				v += r[m] * exp(-sg * (k - trig) / FS) * sin(w * (k - trig) / FS);
			if (amp2 > 0 && k >= k2)
				v += amp2 * r[m] * exp(-sg * (k - k2) / FS) * sin(w * (k - k2) / FS);
		}
		x[k] = (float)v;
	}
}

static void test_double_lpc_grid(void **s)
{
	static const double delays[] = { 0.005, 0.012, 0.04, 0.1, 0.3 };
	static const double amps[] = { 0.4, 0.7, 1.0 };
	static const double noises[] = { 1e-4, 3e-3, 2e-2 };
	const int trig = 128;
	double z, q;

	(void)s;
	work = malloc(sizeof(double) * qc_lpc_work_size(N));
	assert_non_null(work);
	for (size_t ni = 0; ni < 3; ni++) {
		response(trig, 0, 0, noises[ni]);
		q = qc_double_lpc(x, N, trig, FS, work, &z);
		if (q > QC_LPC_RATIO && z > QC_LPC_MIN_Z)
			fail_msg("clean hit, noise %g: flagged (ratio %.3f, z %.1f)", noises[ni], q, z);
		for (size_t di = 0; di < 5; di++)
			for (size_t ai = 0; ai < 3; ai++) {
				response(trig, delays[di], amps[ai], noises[ni]);
				q = qc_double_lpc(x, N, trig, FS, work, &z);
				if (!(q > QC_LPC_RATIO && z > QC_LPC_MIN_Z))
					fail_msg("double hit (+%g s, x%.1f, noise %g) missed: ratio %.3f, z %.1f",
						 delays[di], amps[ai], noises[ni], q, z);
			}
	}
	free(work);
}

/*
 * Measured data (../shared/realdata/pyfrf-5hits, response channel): the
 * clean hits pass; the same records with a second impact superposed (the
 * record itself, delayed and scaled: what a linear structure does) do not.
 */
static void test_double_lpc_measured(void **s)
{
	static const double delays[] = { 0.005, 0.02, 0.1 };
	static const double amps[] = { 0.5, 1.0 };
	const char *path = SHARED_DIR "/realdata/pyfrf-5hits/pyfrf_5hits_force_response_25600Hz_f32.wav";
	SF_INFO info = { 0 };
	SNDFILE *sf;
	float *all, rec[N];
	double z, q;

	(void)s;
	sf = sf_open(path, SFM_READ, &info);
	if (sf == NULL) {
		printf("    %s absent: skipped\n", path);
		skip();
	}
	all = malloc(sizeof(float) * (size_t)info.frames * 2);
	assert_int_equal(sf_readf_float(sf, all, info.frames), info.frames);
	sf_close(sf);
	work = malloc(sizeof(double) * qc_lpc_work_size(N));
	for (int hit = 1; hit < 5; hit++) {		/* hits 2..5: 22 samples of lead-in */
		const int start = hit * 25600, trig = 14;

		for (int k = 0; k < N; k++)
			rec[k] = all[2 * (start + k) + 1];
		q = qc_double_lpc(rec, N, trig, 25600, work, &z);
		if (q > QC_LPC_RATIO && z > QC_LPC_MIN_Z)
			fail_msg("measured hit %d: clean, but flagged (ratio %.3f, z %.1f)", hit + 1, q, z);
		for (size_t di = 0; di < 3; di++)
			for (size_t ai = 0; ai < 2; ai++) {
				int d = (int)(delays[di] * 25600);

				for (int k = 0; k < N; k++)
					rec[k] = all[2 * (start + k) + 1] +
						 (k >= d ? (float)amps[ai] * all[2 * (start + k - d) + 1] : 0);
				q = qc_double_lpc(rec, N, trig, 25600, work, &z);
				if (!(q > QC_LPC_RATIO && z > QC_LPC_MIN_Z))
					fail_msg("measured hit %d + itself at +%g s x%.1f: missed (ratio %.3f, z %.1f)",
						 hit + 1, delays[di], amps[ai], q, z);
			}
	}
	free(work);
	free(all);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_overload),
		cmocka_unit_test(test_double_force),
		cmocka_unit_test(test_levinson_ar1),
		cmocka_unit_test(test_double_lpc_grid),
		cmocka_unit_test(test_double_lpc_measured),
	};

	return cmocka_run_group_tests_name("qc", tests, NULL, NULL);
}

/*
 * test_qc.c - hit quality checks: overload, flat tops, second force pulses
 * (a 0.5 ms rebound, a soft pulse with a shoulder), and a second impact
 * found from the responses alone: rebounds 1 to 4 ms after the first on
 * synthetic wheel hits, rebounds of medium and soft tips at 1 % noise,
 * clean hits of every tip, and measured hits with themselves superposed.
 */
#include "harness.h"

#include "qc.h"
#include "synth.h"

#include <sndfile.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define FS 25600.0
#define N 16384

static float x[N];
static double *work;	/* [qc_second_work_size(N, 2, 25600)]: the group's, for both rates */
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

/* Add a half-sine of width_s at frame k0 to f [N] sampled at fs. */
static void pulse_at(float *f, double fs, int k0, double width_s, double amp)
{
	for (int k = k0; k < N && (k - k0) / fs <= width_s; k++)
		f[k] += (float)(amp * sin(M_PI * (k - k0) / fs / width_s));
}

static void pulse(float *f, int k0, double width_s, double amp)
{
	pulse_at(f, FS, k0, width_s, amp);
}

/* A record's force channel: a clean pulse, a second one, a late small one. */
static void test_double_force(void **s)
{
	const int trig = 128;
	struct qc_second q;

	(void)s;
	for (int k = 0; k < N; k++)
		x[k] = (float)(0.5 * grand());
	pulse(x, trig, 0.0004, 1000);
	assert_int_equal(qc_second_force(x, N, trig, FS, &q), 0);
	assert_false(q.found);						/* one clean pulse */
	assert_true(q.ratio < 0.01);
	assert_near(q.contact_s, 0.0004, 2 / FS);
	pulse(x, trig + (int)(0.006 * FS), 0.0004, 500);
	assert_int_equal(qc_second_force(x, N, trig, FS, &q), 0);
	assert_true(q.found);
	assert_near(q.ratio, 0.5, 0.02);				/* second at half */
	assert_near(q.delay_s, 0.006, 1.5 / FS);			/* peak to peak */
	assert_near(q.score, 0.5 / QC_FORCE_RATIO, 0.2);
	for (int k = 0; k < N; k++)
		x[k] = 0;
	pulse(x, trig, 0.0004, 1000);
	pulse(x, trig + (int)(0.2 * FS), 0.0004, 150);			/* late, small */
	assert_int_equal(qc_second_force(x, N, trig, FS, &q), 0);
	assert_true(q.found);
	assert_near(q.ratio, 0.15, 0.01);
	assert_near(q.delay_s, 0.2, 1.5 / FS);
}

/*
 * A hard tip's rebound 0.5 ms after the first contact (0.1 ms long, so 0.4
 * ms after its end) at 51.2 kHz is caught; a soft 0.5 ms pulse whose falling
 * edge has a shoulder (a second, overlapping push that never lets the
 * force fall below 5 %) is one contact, not a double.
 */
static void test_double_force_short_gap_and_shoulder(void **s)
{
	static float f[N];
	const double fs = 51200;
	const int trig = 256;
	struct qc_second q;

	(void)s;
	for (double amp = 0.3; amp <= 0.81; amp += 0.25) {
		memset(f, 0, sizeof(f));
		pulse_at(f, fs, trig, 0.0001, 1000);
		pulse_at(f, fs, trig + (int)(0.0005 * fs), 0.0001, 1000 * amp);
		assert_int_equal(qc_second_force(f, N, trig, fs, &q), 0);
		if (!q.found)
			fail_msg("a 0.5 ms rebound at x%.2f missed: ratio %.3f", amp, q.ratio);
		assert_near(q.ratio, amp, 0.05);
		assert_near(q.delay_s, 0.0005, 2 / fs);
	}
	memset(f, 0, sizeof(f));
	pulse_at(f, fs, trig, 0.0005, 1000);
	pulse_at(f, fs, trig + (int)(0.00035 * fs), 0.0003, 400);	/* the shoulder */
	assert_int_equal(qc_second_force(f, N, trig, fs, &q), 0);
	if (q.found)
		fail_msg("a soft pulse with a shoulder taken for a double: ratio %.3f", q.ratio);
	assert_true(q.contact_s > 0.0005);	/* one contact, the shoulder included */
}

/*
 * A wheel-like structure (eleven modes from 390 Hz to 4.7 kHz, two close
 * pairs; with heavy > 0, its 4.66 kHz mode damped at that ratio and driven
 * three times as hard) struck by half-sine contacts, a second contact `gap` later at
 * `amp` times the force, made at four times the rate and brought down
 * through an ADC's anti-alias filter; nch response channels (the drive
 * point, a cross point) with Gaussian noise at `noise` of each channel's
 * peak, into rec.
 */
static void wheel_hit(struct synth_rng *rng, double fs, int nch, double contact, double gap,
		      double amp, double noise, double heavy, size_t pre, float rec[][N])
{
	static const double f[] = { 392, 1150, 1158, 1262, 1805, 2180, 2317, 2922, 3691, 3710, 4662 };
	static const double r[] = { 0.006, 0.005, 0.004, 0.02, 0.018, 0.004, 0.016, 0.015, 0.014,
				    0.01, 0.012 };
	static double force[4 * N], acc[4 * N], adc[N];
	double t0 = (double)pre / fs - 0.00005 + synth_uniform(rng) / fs;

	memset(force, 0, sizeof(force));	/* at four times the rate, then the ADC's filter */
	synth_pulse(force, 4 * N, 4 * fs, t0, contact, 1000);
	if (amp > 0)
		synth_pulse(force, 4 * N, 4 * fs, t0 + gap, contact, 1000 * amp);
	for (int c = 0; c < nch; c++) {
		double peak = 0;

		memset(acc, 0, sizeof(acc));
		for (size_t m = 0; m < sizeof(f) / sizeof(f[0]); m++) {
			double fm = f[m] * (0.98 + 0.04 * synth_uniform(rng));
			double zeta = 0.002 + 0.004 * synth_uniform(rng), rm = r[m];

			/* the 4.66 kHz mode damped at `heavy`, driven three times as hard */
			if (heavy > 0 && m == 10) {
				zeta = heavy;
				rm *= 3;
			}
			synth_mode(acc, force, 4 * N, 4 * fs, fm, zeta, rm * (c == 0 ? 1 : (m % 2 ? -0.7 : 0.9)));
		}
		synth_decimate(acc, N, 4, adc);
		for (int k = 0; k < N; k++)
			peak = fabs(adc[k]) > peak ? fabs(adc[k]) : peak;
		for (int k = 0; k < N; k++)
			rec[c][k] = (float)(adc[k] + noise * peak * synth_gauss(rng));
	}
}

/* Found, at the rebound's delay within a contact, its ratio between half and 1.3 times the truth. */
static bool rebound_caught(const struct qc_second *q, double fs, double tip, double gap, double amp)
{
	return q->found && fabs(q->delay_s - gap) <= tip + 1.5 / fs && q->ratio >= 0.5 * amp &&
	       q->ratio <= 1.3 * amp;
}

/* A grid of hits for one rate and channel count. */
struct hits {
	double fs, noise, heavy;	/* heavy: wheel_hit's */
	int nch, clean;			/* clean hits per tip */
	const double *clean_tips, *tips, *gaps, *amps;
	size_t nclean_tips, ntips, ngaps, namps;
	bool quiet;			/* the rebounds missed not printed */
};

/*
 * Clean hits of every clean tip, then rebounds of every tip, gap and
 * amplitude, synthesised and judged: the wrong verdicts, each printed (a
 * clean hit flagged, a rebound missed or found at the wrong delay or ratio).
 */
static int judge_hits(struct synth_rng *rng, const struct hits *h)
{
	static float rec[2][N];
	const float *xs[2] = { rec[0], rec[1] };
	size_t pre = (size_t)(0.005 * h->fs);
	struct qc_second q;
	int wrong = 0;

	for (size_t ti = 0; ti < h->nclean_tips; ti++)
		for (int t = 0; t < h->clean; t++) {
			wheel_hit(rng, h->fs, h->nch, h->clean_tips[ti], 0, 0, h->noise, h->heavy, pre, rec);
			assert_int_equal(qc_second_impact(xs, (size_t)h->nch, N, pre, h->fs, work, &q), 0);
			if (q.found) {
				printf("    clean hit (%.1f kHz, %d ch, tip %g ms, noise %g %%) flagged: ratio %.3f "
				       "at %.2f ms, score %.2f\n", h->fs / 1e3, h->nch, h->clean_tips[ti] * 1e3,
				       h->noise * 100, q.ratio, q.delay_s * 1e3, q.score);
				wrong++;
			}
		}
	for (size_t ti = 0; ti < h->ntips; ti++)
		for (size_t gi = 0; gi < h->ngaps; gi++)
			for (size_t ai = 0; ai < h->namps; ai++) {
				wheel_hit(rng, h->fs, h->nch, h->tips[ti], h->gaps[gi], h->amps[ai], h->noise,
					  h->heavy, pre, rec);
				assert_int_equal(qc_second_impact(xs, (size_t)h->nch, N, pre, h->fs, work, &q), 0);
				if (!rebound_caught(&q, h->fs, h->tips[ti], h->gaps[gi], h->amps[ai])) {
					wrong++;
					if (h->quiet)
						continue;
					printf("    rebound (%.1f kHz, %d ch, tip %g ms, +%g ms, x%.1f, noise %g %%): "
					       "%s, ratio %.3f at %.3f ms, shape %.2f, z %.1f\n", h->fs / 1e3, h->nch,
					       h->tips[ti] * 1e3, h->gaps[gi] * 1e3, h->amps[ai], h->noise * 100,
					       q.found ? "found" : "missed", q.ratio, q.delay_s * 1e3, q.shape, q.z);
				}
			}
	return wrong;
}

/*
 * From the responses alone: rebounds 1 to 4 ms after hard and medium tips
 * at 0.3 to 0.8 of the force, at 51.2 and 25.6 kHz, on one and two
 * channels, are all caught, with their delay within a contact and their
 * ratio between half and 1.3 times the truth; clean hits of hard, medium
 * and soft tips are never flagged.
 */
static void test_second_impact_synthetic(void **s)
{
	static const double rates[] = { 51200, 25600 }, gaps[] = { 0.001, 0.0015, 0.002, 0.003, 0.004 };
	static const double amps[] = { 0.3, 0.5, 0.8 }, tips[] = { 0.0001, 0.00025 };
	static const double clean_tips[] = { 0.0001, 0.00025, 0.0005 };
	struct synth_rng rng;
	int wrong = 0;

	(void)s;
	synth_seed(&rng, 7);
	for (size_t ri = 0; ri < 2; ri++)
		for (int nch = 1; nch <= 2; nch++) {
			struct hits h = { .fs = rates[ri], .noise = 0.001, .nch = nch, .clean = 4,
					  .clean_tips = clean_tips, .tips = tips, .gaps = gaps, .amps = amps,
					  .nclean_tips = 3, .ntips = 2, .ngaps = 5, .namps = 3 };

			wrong += judge_hits(&rng, &h);
		}
	assert_int_equal(wrong, 0);
}

/*
 * At 1 % noise the first spike of a medium or soft tip barely stands out
 * of the prediction error, so the spike test alone misses most rebounds
 * of those tips (35 to 90 % caught before the modal subspace test). From
 * 3 ms on, where the window before the lag is past the first contact,
 * rebounds at 0.3 to 0.8 of the force are all caught, at their delay and
 * ratio, at both rates, on one and two channels; clean hits of the same
 * tips and noise are not flagged. Gaps of 1 to 2 ms at this noise are not
 * resolved for these tips (30 to 90 % in docs/qc-map.md): that target is
 * open; test_second_impact_noisy_short counts them.
 */
static void test_second_impact_noisy(void **s)
{
	static const double rates[] = { 51200, 25600 }, gaps[] = { 0.003, 0.005, 0.02, 0.1 };
	static const double amps[] = { 0.3, 0.5, 0.8 }, tips[] = { 0.00025, 0.0005 };
	struct synth_rng rng;
	int wrong = 0;

	(void)s;
	synth_seed(&rng, 11);
	for (size_t ri = 0; ri < 2; ri++)
		for (int nch = 1; nch <= 2; nch++)
			for (size_t ti = 0; ti < 2; ti++) {
				struct hits h = { .fs = rates[ri], .noise = 0.01, .nch = nch, .clean = 3,
						  .clean_tips = &tips[ti], .tips = &tips[ti], .gaps = gaps,
						  .amps = amps, .nclean_tips = 1, .ntips = 1, .ngaps = 4,
						  .namps = 3 };

				wrong += judge_hits(&rng, &h);
			}
	assert_int_equal(wrong, 0);
}

/*
 * At 1 % noise, 1, 1.5 and 2 ms after a medium or a soft tip, at 0.5 and
 * 0.8 of the force: with the subspace test from 3 ms only (as it was),
 * 105 of the 144 are caught; from 1 ms on (a window before the lag of
 * 0.25 to 1.25 ms) it catches 10 more: 115, each at its delay and ratio;
 * at least 112 asserted, and none of 48 clean hits of those tips flagged.
 * Not every one: what is resolved cell by cell is measured by qcmap
 * (docs/qc-map.md).
 */
static void test_second_impact_noisy_short(void **s)
{
	static const double rates[] = { 51200, 25600 }, gaps[] = { 0.001, 0.0015, 0.002 };
	static const double amps[] = { 0.5, 0.8 }, tips[] = { 0.00025, 0.0005 };
	struct synth_rng rng;
	int missed = 0, flagged = 0;

	(void)s;
	synth_seed(&rng, 17);
	for (size_t ri = 0; ri < 2; ri++)
		for (int nch = 1; nch <= 2; nch++)
			for (size_t ti = 0; ti < 2; ti++)
				for (int rep = 0; rep < 3; rep++) {
					struct hits c = { .fs = rates[ri], .noise = 0.01, .nch = nch, .clean = 2,
							  .clean_tips = &tips[ti], .nclean_tips = 1 };
					struct hits h = { .fs = rates[ri], .noise = 0.01, .nch = nch,
							  .tips = &tips[ti], .gaps = gaps, .amps = amps,
							  .ntips = 1, .ngaps = 3, .namps = 2, .quiet = true };

					flagged += judge_hits(&rng, &c);
					missed += judge_hits(&rng, &h);
				}
	printf("    %d of 144 rebounds caught, %d of 48 clean hits flagged\n", 144 - missed, flagged);
	assert_int_equal(flagged, 0);
	assert_true(144 - missed >= 112);
}

/*
 * A structure with one mode damped at 3 to 5 %, strongly driven: gone 2
 * to 3 ms after the hit, it weighs little in the 20 ms the predictor is
 * fitted on, and its ringing at 1 ms was taken for a rebound (28 of these
 * clean hits, at 1.0 to 1.1 ms, without the second whitening stage of
 * qc.h). At 51.2 kHz, with it, clean hits of hard, medium and soft
 * tips at 0.1 to 1 % noise are never flagged, on one and two channels; and
 * rebounds of a hard tip 1.5 to 4 ms later at 0.5 and 0.8 of the force are
 * still caught, at their delay and ratio.
 */
static void test_second_impact_heavy_mode(void **s)
{
	static const double noises[] = { 0.001, 0.003, 0.01 }, clean_tips[] = { 0.0001, 0.00025, 0.0005 };
	static const double tips[] = { 0.0001 }, gaps[] = { 0.0015, 0.002, 0.004 }, amps[] = { 0.5, 0.8 };
	struct synth_rng rng;
	int wrong = 0;

	(void)s;
	synth_seed(&rng, 13);
	for (int nch = 1; nch <= 2; nch++)
		for (size_t ni = 0; ni < 3; ni++)
			for (int rep = 0; rep < 4; rep++) {
				struct hits h = { .fs = 51200, .noise = noises[ni], .nch = nch, .clean = 3,
						  .heavy = 0.03 + 0.02 * synth_uniform(&rng),
						  .clean_tips = clean_tips, .nclean_tips = 3, .tips = tips,
						  .ntips = ni == 0 && rep == 0, .gaps = gaps, .ngaps = 3,
						  .amps = amps, .namps = 2 };

				wrong += judge_hits(&rng, &h);
			}
	assert_int_equal(wrong, 0);
}

/*
 * A response channel that saw nothing of the hit (a sensor off its base, a
 * broken cable: noise alone) must not blind the joint test: rebounds 1 to
 * 3 ms after hard and medium tips that the drive point shows are caught
 * with it as well, their delay and ratio as the synthesis made them, and
 * clean hits stay clean.
 */
static void test_second_impact_dead_channel(void **s)
{
	static const double gaps[] = { 0.001, 0.002, 0.003 }, amps[] = { 0.3, 0.8 };
	static const double tips[] = { 0.0001, 0.00025 };
	static float rec[2][N];
	const float *xs[2] = { rec[0], rec[1] };
	const double fs = 51200;
	const size_t pre = (size_t)(0.005 * fs);
	struct synth_rng rng;
	struct qc_second q;
	int wrong = 0;

	(void)s;
	synth_seed(&rng, 11);
	for (size_t ti = 0; ti < 2; ti++)
		for (size_t gi = 0; gi <= 3; gi++)
			for (size_t ai = 0; ai < 2; ai++) {
				double gap = gi < 3 ? gaps[gi] : 0, amp = gi < 3 ? amps[ai] : 0;

				wheel_hit(&rng, fs, 1, tips[ti], gap, amp, 0.001, 0, pre, rec);
				for (int k = 0; k < N; k++)
					rec[1][k] = (float)(1e-3 * synth_gauss(&rng));
				assert_int_equal(qc_second_impact(xs, 2, N, pre, fs, work, &q), 0);
				if (amp == 0 ? q.found : !rebound_caught(&q, fs, tips[ti], gap, amp)) {
					printf("    tip %g ms, +%g ms, x%.1f, a dead second channel: %s, ratio "
					       "%.3f at %.3f ms\n", tips[ti] * 1e3, gap * 1e3, amp,
					       q.found ? "found" : "missed", q.ratio, q.delay_s * 1e3);
					wrong++;
				}
			}
	assert_int_equal(wrong, 0);
}

/*
 * Measured data (../shared/realdata/pyfrf-5hits, the response channel, no
 * force): the five hits pass; each record with itself superposed 1, 2 and
 * 5 ms later at half its size (what a linear structure does with a second
 * impact) is flagged, at that delay.
 */
static void test_second_impact_measured(void **s)
{
	static const double delays[] = { 0.001, 0.002, 0.005 };
	const char *path = SHARED_DIR "/realdata/pyfrf-5hits/pyfrf_5hits_force_response_25600Hz_f32.wav";
	SF_INFO info = { 0 };
	SNDFILE *sf;
	float *all, rec[N];
	const float *xs[1] = { rec };
	struct qc_second q;

	(void)s;
	sf = sf_open(path, SFM_READ, &info);
	if (sf == NULL) {
		printf("    %s absent: skipped\n", path);
		skip();
	}
	all = malloc(sizeof(float) * (size_t)info.frames * 2);
	assert_int_equal(sf_readf_float(sf, all, info.frames), info.frames);
	sf_close(sf);
	for (int hit = 0; hit < 5; hit++) {
		const int start = hit * 25600, trig = 14;

		for (int k = 0; k < N; k++)
			rec[k] = all[2 * (start + k) + 1];
		assert_int_equal(qc_second_impact(xs, 1, N, trig, 25600, work, &q), 0);
		if (q.found)
			fail_msg("measured hit %d: clean, but flagged (ratio %.3f at %.2f ms, score %.2f)",
				 hit + 1, q.ratio, q.delay_s * 1e3, q.score);
		for (size_t di = 0; di < 3; di++) {
			int d = (int)lround(delays[di] * 25600);

			for (int k = 0; k < N; k++)
				rec[k] = all[2 * (start + k) + 1] + (k >= d ? 0.5f * all[2 * (start + k - d) + 1] : 0);
			assert_int_equal(qc_second_impact(xs, 1, N, trig, 25600, work, &q), 0);
			if (!q.found || fabs(q.delay_s - d / 25600.0) > 2 / 25600.0)
				fail_msg("measured hit %d + itself at +%g ms x0.5: %s (ratio %.3f at %.2f ms, "
					 "score %.2f)", hit + 1, delays[di] * 1e3, q.found ? "found" : "missed",
					 q.ratio, q.delay_s * 1e3, q.score);
		}
	}
	free(all);
}

/* One work array for every test: 25.6 kHz needs more than 51.2 (one halving, not two). */
static int setup(void **s)
{
	(void)s;
	work = malloc(sizeof(double) * qc_second_work_size(N, 2, 25600));
	return work ? 0 : -1;
}

static int teardown(void **s)
{
	(void)s;
	free(work);
	return 0;
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_overload),
		cmocka_unit_test(test_double_force),
		cmocka_unit_test(test_double_force_short_gap_and_shoulder),
		cmocka_unit_test(test_second_impact_synthetic),
		cmocka_unit_test(test_second_impact_noisy),
		cmocka_unit_test(test_second_impact_noisy_short),
		cmocka_unit_test(test_second_impact_heavy_mode),
		cmocka_unit_test(test_second_impact_dead_channel),
		cmocka_unit_test(test_second_impact_measured),
	};

	return cmocka_run_group_tests_name("qc", tests, setup, teardown);
}

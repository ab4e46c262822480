/*
 * test_fit.c - a run's modes (fit.h) from synthetic hits with known modes:
 * without a hammer (the accepted records' free decays) and with one (H1
 * under the default exponential window, the window's decay taken out).
 *
 * The structure has what makes wheels hard: a mode at zeta 0.1 % and one
 * at 5 %, a weak mode 30 dB under the strongest, a pair 0.5 % apart whose
 * shapes differ on the two channels, and a mode 1 % above the drive
 * point's antiresonance. The hits are made at four times the rate and
 * brought down through an ADC's anti-alias filter (synth.h), with noise.
 * Every mode in the band must come back within 0.1 % in frequency and 10 %
 * in damping, at most 10 % of the listed modes spurious, and the pair's
 * shapes must differ as they were made to.
 */
#include "harness.h"

#include "fit.h"
#include "spec.h"
#include "synth.h"

#include <complex.h>
#include <errno.h>
#include <stdbool.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define OVER 4
#define NHITS 5
#define NRESP 2

/* Frequency [Hz], damping, residue on the two responses [1/kg]; peak level R / (2 zeta). */
static const struct tmode {
	double f, zeta, r[NRESP];
} modes[] = {
	{ 400, 0.001, { 1.0, 0.6 } },		/* zeta 0.1 %, the strongest: 500 */
	{ 1150, 0.004, { 2.0, -1.2 } },
	{ 1800, 0.003, { 0.095, 0.07 } },	/* 30 dB under the strongest */
	{ 2400, 0.002, { 1.0, 1.0 } },		/* a pair 0.5 % apart ... */
	{ 2412, 0.002, { 0.8, -0.8 } },		/* ... in phase on one channel, not the other */
	{ 3000, 0.003, { 1.2, 0.9 } },
	{ 3150, 0.003, { 0.3, 0.2 } },		/* the drive point's antiresonance at 3120 Hz */
	{ 4200, 0.05, { 3.0, 2.0 } },		/* zeta 5 % */
};
#define NMODES (sizeof(modes) / sizeof(modes[0]))

/* Hit h's records [nch][block] at rate: force first when hammer, then the responses. */
static void make_hit(float *rec, size_t block, double rate, size_t pre, bool hammer, int h,
		     struct synth_rng *rng)
{
	size_t n = block * OVER, nch = NRESP + hammer;
	double *f = calloc(n, sizeof(double)), *acc = malloc(sizeof(double) * n);
	double *out = malloc(sizeof(double) * block);
	double t0 = ((double)pre - 2 + synth_uniform(rng)) / rate;

	synth_pulse(f, n, rate * OVER, t0, 0.00015, 800.0 + 100.0 * h);
	for (size_t c = 0; c < nch; c++) {
		double peak = 0;

		if (hammer && c == 0) {
			memcpy(acc, f, sizeof(double) * n);
		} else {
			memset(acc, 0, sizeof(double) * n);
			for (size_t m = 0; m < NMODES; m++)
				synth_mode(acc, f, n, rate * OVER, modes[m].f, modes[m].zeta,
					   modes[m].r[c - hammer]);
		}
		synth_decimate(acc, block, OVER, out);
		for (size_t k = 0; k < block; k++)
			peak = fmax(peak, fabs(out[k]));
		for (size_t k = 0; k < block; k++)	/* noise at 0.05 % of the peak */
			rec[c * block + k] = (float)(out[k] + 0.0005 * peak * synth_gauss(rng));
	}
	free(f);
	free(acc);
	free(out);
}

/* Every mode found within 0.1 % and 10 %, at most 10 % spurious; the pair's shapes. */
static void check(const struct fit_result *res, const char *what)
{
	int spurious = 0, pair[2] = { -1, -1 };

	printf("    %s: %zu modes, fit %.5f %.5f\n", what, res->nmodes, res->fit[0], res->fit[1]);
	for (size_t i = 0; i < res->nmodes; i++) {
		const struct fit_mode *m = &res->modes[i];
		int match = 0;

		for (size_t t = 0; t < NMODES; t++)
			match |= fabs(m->freq_hz - modes[t].f) < 0.005 * modes[t].f;
		spurious += !match;
		printf("      %9.3f Hz  zeta %.5f  stable %2d  mpc %.3f  shape %.3f/%+.0f %.3f/%+.0f%s\n",
		       m->freq_hz, m->zeta, m->stable, m->mpc, cabs(m->shape[0]),
		       carg(m->shape[0]) * 180 / M_PI, cabs(m->shape[1]), carg(m->shape[1]) * 180 / M_PI,
		       match ? "" : "  (spurious)");
	}
	for (size_t t = 0; t < NMODES; t++) {
		int found = -1;

		for (size_t i = 0; i < res->nmodes; i++)
			if (fabs(res->modes[i].freq_hz - modes[t].f) <= 0.001 * modes[t].f)
				found = (int)i;
		if (found < 0)
			fail_msg("%s: the mode at %.0f Hz not found within 0.1 %%", what, modes[t].f);
		if (fabs(res->modes[found].zeta - modes[t].zeta) > 0.1 * modes[t].zeta)
			fail_msg("%s: the mode at %.0f Hz: zeta %.5f, made %.5f (more than 10 %% off)", what,
				 modes[t].f, res->modes[found].zeta, modes[t].zeta);
		if (modes[t].f == 2400 || modes[t].f == 2412)
			pair[modes[t].f == 2412] = found;
	}
	if (10 * spurious > (int)res->nmodes)
		fail_msg("%s: %d of %zu modes spurious", what, spurious, res->nmodes);
	/* the pair: ch 2 / ch 1 is +1 for the first and -1 for the second */
	for (int p = 0; p < 2; p++) {
		const double complex *s = res->modes[pair[p]].shape;
		double complex q = s[1] / s[0];
		double want = p == 0 ? 1.0 : -1.0;

		if (cabs(q - want) > 0.1)
			fail_msg("%s: the pair's mode %d: ch2/ch1 %.3f%+.3fi, made %.0f", what, p + 1, creal(q),
				 cimag(q), want);
	}
}

static void run_case(double rate, size_t block, bool hammer)
{
	size_t pre = (size_t)llround(0.005 * rate), nch = NRESP + hammer;
	struct fit_params fp = { .nch = nch, .force_ch = hammer ? 0 : -1, .block = block, .pre = pre,
				 .rate = rate, .fmin = 100, .fmax = 5000 };
	struct spec_params sp = { .nfft = block, .rate = rate, .nch = nch, .force_ch = hammer ? 0 : -1,
				  .pre = pre, .window = SPEC_WIN_EXP, .exp_end = 0.01,
				  .force_window = 0.005 };
	struct fit_result *res = malloc(sizeof(*res));
	float *rec = malloc(sizeof(float) * nch * block);
	struct synth_rng rng;
	struct spec *s = NULL;
	struct fit *f = NULL;
	char what[64];

	synth_seed(&rng, (uint64_t)rate + hammer);
	assert_int_equal(fit_create(&f, &fp), 0);
	assert_int_equal(spec_create(&s, &sp), 0);
	for (int h = 0; h < NHITS; h++) {
		make_hit(rec, block, rate, pre, hammer, h, &rng);
		spec_add(s, rec);
		fit_add_record(f, rec);
	}
	assert_true(fit_run(f, s, res) > 0);
	assert_int_equal(res->source, hammer ? FIT_H1 : FIT_SPECTRA);
	snprintf(what, sizeof(what), "%.1f kHz, %s", rate / 1000, hammer ? "H1" : "no hammer");
	check(res, what);
	assert_true(res->nchart > res->nmodes);
	fit_destroy(f);
	spec_destroy(s);
	free(rec);
	free(res);
}

static void test_no_hammer_51k2(void **state)
{
	(void)state;
	run_case(51200, 32768, false);
}

static void test_no_hammer_25k6(void **state)
{
	(void)state;
	run_case(25600, 16384, false);
}

static void test_hammer_51k2(void **state)
{
	(void)state;
	run_case(51200, 32768, true);
}

static void test_hammer_25k6(void **state)
{
	(void)state;
	run_case(25600, 16384, true);
}

/* Nothing to fit: no record, or no H1 yet. */
static void test_nothing(void **state)
{
	struct fit_params fp = { .nch = 2, .force_ch = -1, .block = 4096, .pre = 128, .rate = 25600,
				 .fmin = 100, .fmax = 5000 };
	struct fit_result *res = malloc(sizeof(*res));
	struct fit *f = NULL;

	(void)state;
	assert_int_equal(fit_create(&f, &fp), 0);
	assert_int_equal(fit_run(f, NULL, res), 0);
	assert_int_equal(res->source, FIT_NONE);
	assert_int_equal(res->nmodes, 0);
	fit_destroy(f);
	fp.nch = 1;
	fp.force_ch = 0;	/* a hammer and no response */
	assert_int_equal(fit_create(&f, &fp), -EINVAL);
	fp.nch = 2;
	fp.force_ch = -1;
	fp.pre = 4090;		/* no free decay in the record */
	assert_int_equal(fit_create(&f, &fp), -EINVAL);
	fit_destroy(NULL);
	free(res);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_no_hammer_51k2),
		cmocka_unit_test(test_no_hammer_25k6),
		cmocka_unit_test(test_hammer_51k2),
		cmocka_unit_test(test_hammer_25k6),
		cmocka_unit_test(test_nothing),
	};

	return cmocka_run_group_tests_name("fit", tests, NULL, NULL);
}

/*
 * bench_fit.c - the time of a run's modal fit (fit.h), as run_save makes it
 * when a run is stored: without a hammer, every accepted record's DFT into
 * the average and the fit; with one, the fit of the averaged H1. Records of
 * block 16384 at 51.2 kHz (the default band, 100 Hz to 5 kHz), ten hits on
 * a wheel-like structure of ten modes, two and four response channels.
 * Five repetitions each; the slowest is reported against the target
 * (<= 100 ms at 2 channels).
 */
#include "bench_fit.h"
#include "fit.h"
#include "spec.h"
#include "synth.h"

#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define BLOCK 16384
#define RATE 51200.0
#define HITS 10
#define REPS 5
#define TARGET_MS 100.0

static const struct { double f, zeta, r; } wheel[] = {
	{ 392, 0.006, 0.006 }, { 1150, 0.004, 0.005 }, { 1262, 0.004, 0.02 },
	{ 1805, 0.003, 0.018 }, { 2180, 0.003, 0.004 }, { 2317, 0.003, 0.016 },
	{ 2922, 0.0025, 0.015 }, { 3394, 0.002, 0.004 }, { 3691, 0.002, 0.014 },
	{ 4662, 0.002, 0.012 },
};

static double ms_now(void)
{
	struct timespec t;

	clock_gettime(CLOCK_MONOTONIC, &t);
	return 1e3 * (double)t.tv_sec + 1e-6 * (double)t.tv_nsec;
}

/* HITS records of nch channels (force first with a hammer) into recs [HITS][nch][BLOCK]. */
static void make_records(float *recs, size_t nch, bool hammer, size_t pre)
{
	double *f = malloc(sizeof(double) * BLOCK), *acc = malloc(sizeof(double) * BLOCK);
	struct synth_rng rng;

	synth_seed(&rng, 99);
	for (int h = 0; h < HITS; h++) {
		memset(f, 0, sizeof(double) * BLOCK);
		synth_pulse(f, BLOCK, RATE, (double)(pre - 2) / RATE, 0.0002, 900 + 20 * h);
		for (size_t c = 0; c < nch; c++) {
			float *x = recs + ((size_t)h * nch + c) * BLOCK;

			memset(acc, 0, sizeof(double) * BLOCK);
			if (hammer && c == 0)
				memcpy(acc, f, sizeof(double) * BLOCK);
			else
				for (size_t m = 0; m < sizeof(wheel) / sizeof(wheel[0]); m++)
					synth_mode(acc, f, BLOCK, RATE, wheel[m].f, wheel[m].zeta,
						   wheel[m].r * (1.0 + 0.3 * (double)c) * (m % 2 && c % 2 ? -1 : 1));
			for (size_t k = 0; k < BLOCK; k++)
				x[k] = (float)(acc[k] + 0.05 * synth_gauss(&rng));
		}
	}
	free(f);
	free(acc);
}

/* The slowest of REPS fits of nresp responses [ms]; *nmodes: what the last found. */
static double time_fit(size_t nresp, bool hammer, int *nmodes)
{
	size_t nch = nresp + hammer, pre = (size_t)(0.005 * RATE);
	struct fit_params fp = { .nch = nch, .force_ch = hammer ? 0 : -1, .block = BLOCK, .pre = pre,
				 .rate = RATE, .fmin = 100, .fmax = 5000 };
	struct spec_params sp = { .nfft = BLOCK, .rate = RATE, .nch = nch, .force_ch = hammer ? 0 : -1,
				  .pre = pre, .window = SPEC_WIN_EXP, .exp_end = 0.01, .force_window = 0.005 };
	float *recs = malloc(sizeof(float) * HITS * nch * BLOCK);
	struct fit_result *res = malloc(sizeof(*res));
	struct spec *s = NULL;
	double worst = 0;

	make_records(recs, nch, hammer, pre);
	if (spec_create(&s, &sp) < 0)
		exit(1);
	for (int h = 0; h < HITS; h++)
		spec_add(s, recs + (size_t)h * nch * BLOCK);
	for (int rep = 0; rep < REPS; rep++) {
		struct fit *f = NULL;
		double t0 = ms_now(), t;

		if (fit_create(&f, &fp) < 0)
			exit(1);
		for (int h = 0; h < HITS; h++)
			fit_add_record(f, recs + (size_t)h * nch * BLOCK);
		*nmodes = fit_run(f, s, res);
		fit_destroy(f);
		t = ms_now() - t0;
		worst = t > worst ? t : worst;
	}
	spec_destroy(s);
	free(recs);
	free(res);
	return worst;
}

int bench_fit(void)
{
	int ok = 1;

	for (int hammer = 0; hammer < 2; hammer++)
		for (size_t nresp = 2; nresp <= 4; nresp += 2) {
			int n = 0;
			double ms = time_fit(nresp, hammer, &n);

			printf("bench: modal fit, %zu responses%s, block %d at 51.2 kHz, %d hits: %.1f ms "
			       "per run, slowest of %d (%d modes)%s\n", nresp, hammer ? " + hammer (H1)" : " (records)",
			       BLOCK, HITS, ms, REPS, n, nresp == 2 ? " (<= 100)" : "");
			if (nresp == 2 && ms > TARGET_MS)
				ok = 0;
		}
	return ok;
}

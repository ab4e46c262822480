/*
 * qcmap.c - the detection map of a second impact found from the responses
 * alone (qc_second_impact), over synthetic hits.
 *
 *   qcmap [--small] [--trials N] [--noise FRACTION] [--rate HZ] [--check] [-o FILE.md]
 *
 * Each hit is a wheel-like structure (ten modes from 390 Hz to 4.7 kHz with
 * three close pairs, their frequencies, damping and residues drawn anew per
 * hit; one hit in four has one strong mode and thirty weak ones up to
 * 0.45 fs, more than the predictor can whiten, and another one in four a
 * mode damped at 3 to 5 %, strongly driven) struck by a half-sine
 * contact, and, for a double hit, by a second contact of the same duration
 * `gap` later at `amp` times the force, made at four times the rate and
 * brought down through an ADC's anti-alias filter (0.45 fs), with Gaussian
 * noise at a fraction of each channel's peak, in a record of the default
 * configuration (block 32768 frames, 5 ms before the trigger). Channel 1 is the drive point;
 * channel 2 a cross point with residues of either sign and its own noise.
 *
 * It prints a Markdown report (and writes it to FILE.md): the detection
 * rate per cell of the grid, the false positives on clean hits per tip and
 * noise, and the resolution limit measured. --small runs a reduced grid
 * (the test suite's); --noise and --rate keep one level of those axes;
 * --check exits 1 when a cell with gap >= 1 ms and
 * amplitude >= 0.3 detects less than 95 %, or a clean hit is flagged. The
 * same arguments give the same report, bit for bit.
 */
#include "qc.h"
#include "synth.h"

#include <errno.h>
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define BLOCK 32768
#define PRE_S 0.005
#define MAXMODES 48
#define NCH_MAX 2
#define QCMAP_MAX_CONTACT 0.5	/* [ms] the tips the targets are for; softer ones are shown apart */

struct axis {
	const double *v;
	size_t n;
};

struct grid {
	struct axis gap, amp, contact, noise, rate;
	const int *chans;
	size_t nchans;
	int trials;		/* double hits per cell */
	int clean;		/* clean hits per (rate, channels, contact, noise) */
	struct axis clean_contact;	/* tips of the clean hits */
};

#define AX(a) { a, sizeof(a) / sizeof(a[0]) }
static const double full_gap[] = { 0.5, 0.75, 1, 1.5, 2, 3, 5, 10, 50, 200 };
static const double full_amp[] = { 0.2, 0.3, 0.5, 0.8, 1.0 };
static const double full_contact[] = { 0.1, 0.25, 0.5 };
static const double clean_contacts[] = { 0.1, 0.25, 0.5, 1.0 };
static const double full_noise[] = { 0.001, 0.003, 0.01 };
static const double full_rate[] = { 25600, 51200 };
static const int full_chans[] = { 1, 2 };
static const double small_gap[] = { 1, 2, 4, 50 };
static const double small_amp[] = { 0.3, 0.8 };
static const double small_contact[] = { 0.1, 0.5 };
static const double small_noise[] = { 0.01 };

/* The wheel's modes: frequency [Hz], damping, drive-point residue [1/kg]. */
static const struct { double f, zeta, r; } wheel[] = {
	{ 392, 0.006, 0.006 }, { 1150, 0.004, 0.005 }, { 1262, 0.004, 0.02 },
	{ 1805, 0.003, 0.018 }, { 2180, 0.003, 0.004 }, { 2317, 0.003, 0.016 },
	{ 2922, 0.0025, 0.015 }, { 3394, 0.002, 0.004 }, { 3691, 0.002, 0.014 },
	{ 4662, 0.002, 0.012 },
};
#define NWHEEL (sizeof(wheel) / sizeof(wheel[0]))

struct mode {
	double f, zeta, r[NCH_MAX];
};

/* One hit's structure, drawn from rng (hit: its number, for the one-in-four variant). */
static size_t draw_modes(struct synth_rng *rng, double fs, int hit, struct mode *m)
{
	bool weak = hit % 4 == 3, heavy = hit % 4 == 1;
	size_t n = 0, strong = (size_t)(synth_uniform(rng) * NWHEEL);

	for (size_t i = 0; i < NWHEEL; i++) {
		double g = weak ? (i == strong ? 8.0 : 0.1) : 0.5 + synth_uniform(rng);

		m[n].f = wheel[i].f * (0.97 + 0.06 * synth_uniform(rng));
		m[n].zeta = wheel[i].zeta * (0.5 + 1.5 * synth_uniform(rng));
		if (heavy && i == strong) {	/* one mode damped at 3 to 5 %, strongly driven */
			m[n].zeta = 0.03 + 0.02 * synth_uniform(rng);
			g *= 3;
		}
		m[n].r[0] = wheel[i].r * g;
		m[n].r[1] = wheel[i].r * g * (synth_uniform(rng) < 0.5 ? -1 : 1) * (0.3 + 1.2 * synth_uniform(rng));
		n++;
		if (i == 1 || i == 4 || i == 8) {	/* a close pair: 0.3 to 1 % apart */
			m[n] = m[n - 1];
			m[n].f *= 1.003 + 0.007 * synth_uniform(rng);
			m[n].r[1] = -m[n].r[1];
			n++;
		}
	}
	for (int i = 0; weak && i < 30 && n < MAXMODES; i++, n++) {
		m[n].f = 150 + (0.45 * fs - 150) * synth_uniform(rng);
		m[n].zeta = 0.001 + 0.009 * synth_uniform(rng);
		m[n].r[0] = 0.0005 * (0.5 + synth_uniform(rng));
		m[n].r[1] = 0.0005 * (synth_uniform(rng) - 0.5) * 2;
	}
	return n;
}

/* Work buffers, sized for the largest record; the hit is made at OVER times the rate. */
#define OVER 4
static double force[BLOCK * OVER], acc[BLOCK * OVER], out_acc[BLOCK];
static float rec[NCH_MAX][BLOCK];
static double *work;

/* Synthesise one hit (amp 0: clean) and judge it. */
static bool judge(struct synth_rng *rng, int hit, double fs, int nch, double contact_s, double gap_s,
		  double amp, double noise, struct qc_second *out)
{
	struct mode m[MAXMODES];
	size_t nm = draw_modes(rng, fs, hit, m), pre = (size_t)llround(PRE_S * fs);
	double t0 = (double)pre / fs - 0.00005 + synth_uniform(rng) / fs;
	const float *x[NCH_MAX];

	memset(force, 0, sizeof(force));
	synth_pulse(force, BLOCK * OVER, fs * OVER, t0, contact_s, 1000.0);
	if (amp > 0)
		synth_pulse(force, BLOCK * OVER, fs * OVER, t0 + gap_s, contact_s, 1000.0 * amp);
	for (int c = 0; c < nch; c++) {
		double peak = 0;

		memset(acc, 0, sizeof(acc));
		for (size_t i = 0; i < nm; i++)
			synth_mode(acc, force, BLOCK * OVER, fs * OVER, m[i].f, m[i].zeta, m[i].r[c]);
		synth_decimate(acc, BLOCK, OVER, out_acc);	/* the ADC's anti-alias filter */
		for (size_t k = 0; k < BLOCK; k++)
			peak = fabs(out_acc[k]) > peak ? fabs(out_acc[k]) : peak;
		for (size_t k = 0; k < BLOCK; k++)
			rec[c][k] = (float)(out_acc[k] + noise * peak * synth_gauss(rng));
		x[c] = rec[c];
	}
	qc_second_impact(x, (size_t)nch, BLOCK, pre, fs, work, out);
	if (getenv("QCMAP_TRACE"))
		fprintf(stderr, "fs %5.0f ch %d T %.2f gap %6.2f amp %.1f noise %.3f hit %d: %s ratio %.3f "
			"at %.3f ms shape %.2f z %.1f contact %.3f ms\n", fs, nch, contact_s * 1e3, gap_s * 1e3,
			amp, noise, hit, out->found ? "FOUND" : "-", out->ratio, out->delay_s * 1e3, out->shape,
			out->z, out->contact_s * 1e3);
	return out->found;
}

/* The index of a cell in the hit counts. */
static size_t cell_of(const struct grid *g, size_t ri, size_t ci, size_t ti, size_t ni, size_t ai,
		      size_t gi)
{
	return ((((ri * g->nchans + ci) * g->contact.n + ti) * g->noise.n + ni) * g->amp.n + ai) *
		       g->gap.n + gi;
}

/* The shortest gap from which every cell of tip ti and noise ni (any if ni < 0) with amp >= 0.3 detects 95 %. */
static double gap_limit(const struct grid *g, const int *hits, size_t ti, long ni)
{
	double limit = -1;

	for (size_t gi = g->gap.n; gi-- > 0;) {
		for (size_t ri = 0; ri < g->rate.n; ri++)
			for (size_t ci = 0; ci < g->nchans; ci++)
				for (size_t n = 0; n < g->noise.n; n++)
					for (size_t ai = 0; ai < g->amp.n; ai++)
						if ((ni < 0 || (size_t)ni == n) && g->amp.v[ai] >= 0.3 &&
						    hits[cell_of(g, ri, ci, ti, n, ai, gi)] < 0.95 * g->trials)
							return limit;
		limit = g->gap.v[gi];
	}
	return limit;
}

/* "noise 0.1 %: from 1 ms; ..." for tip ti (a static buffer). */
static const char *tip_limit(const struct grid *g, const int *hits, size_t ti)
{
	static char buf[512];
	size_t n = 0;

	for (size_t ni = 0; ni < g->noise.n; ni++) {
		double l = gap_limit(g, hits, ti, (long)ni);

		if (l < 0)
			n += (size_t)snprintf(buf + n, sizeof(buf) - n, "%snoise %g %%: not within the grid",
					      ni ? "; " : "", g->noise.v[ni] * 100);
		else
			n += (size_t)snprintf(buf + n, sizeof(buf) - n, "%snoise %g %%: from %g ms",
					      ni ? "; " : "", g->noise.v[ni] * 100, l);
	}
	return buf;
}

static int run(const struct grid *g, FILE *md, bool check)
{
	size_t ncells = g->rate.n * g->nchans * g->contact.n * g->noise.n * g->amp.n * g->gap.n;
	int *hits = calloc(ncells, sizeof(int)), fp_total = 0, clean_total = 0, bad = 0;
	int fp_soft = 0, soft_total = 0;
	double worst = 1.0, limit = 0;
	char worst_cell[160] = "none";
	struct qc_second out;
	struct synth_rng rng;
	size_t cell = 0;

	if (hits == NULL)
		return 1;
	synth_seed(&rng, 20261216);
	for (size_t ri = 0; ri < g->rate.n; ri++)
		for (size_t ci = 0; ci < g->nchans; ci++)
			for (size_t ti = 0; ti < g->contact.n; ti++)
				for (size_t ni = 0; ni < g->noise.n; ni++)
					for (size_t ai = 0; ai < g->amp.n; ai++)
						for (size_t gi = 0; gi < g->gap.n; gi++, cell++)
							for (int t = 0; t < g->trials; t++)
								hits[cell] += judge(&rng, t, g->rate.v[ri], g->chans[ci],
									g->contact.v[ti] * 1e-3, g->gap.v[gi] * 1e-3,
									g->amp.v[ai], g->noise.v[ni], &out);
	fprintf(md, "# Second impacts without a force channel: the detection map\n\n"
		"Made by `make qcmap` (tools/qcmap.c) with %s: every number below is measured.\n"
		"Each cell is the share of %d synthetic double hits flagged. A double hit is a\n"
		"half-sine contact and a second one of the same duration, `gap` ms later at `amp`\n"
		"times its force, on a wheel-like structure drawn anew for every hit (ten modes,\n"
		"three close pairs; one hit in four with one strong mode and thirty weak ones,\n"
		"another one in four with one mode damped at 3 to 5 %%, strongly driven),\n"
		"made at four times the rate and brought down through an ADC's anti-alias\n"
		"filter (0.45 fs), with Gaussian noise at a fraction of each channel's peak, in\n"
		"records of the default configuration (32768 frames). Channel 1 is the drive\n"
		"point, channel 2 a cross point.\n\n", g->trials >= 20 ? "the full grid" : "a reduced grid", g->trials);
	cell = 0;
	for (size_t ri = 0; ri < g->rate.n; ri++)
		for (size_t ci = 0; ci < g->nchans; ci++) {
			fprintf(md, "## %.1f kHz, %d response channel%s\n\n| contact ms | noise %% | amp |",
				g->rate.v[ri] / 1000, g->chans[ci], g->chans[ci] > 1 ? "s" : "");
			for (size_t gi = 0; gi < g->gap.n; gi++)
				fprintf(md, " %g ms |", g->gap.v[gi]);
			fputs("\n|---|---|---|", md);
			for (size_t gi = 0; gi < g->gap.n; gi++)
				fputs("---|", md);
			fputc('\n', md);
			for (size_t ti = 0; ti < g->contact.n; ti++)
				for (size_t ni = 0; ni < g->noise.n; ni++)
					for (size_t ai = 0; ai < g->amp.n; ai++) {
						fprintf(md, "| %g | %g | %g |", g->contact.v[ti], g->noise.v[ni] * 100,
							g->amp.v[ai]);
						for (size_t gi = 0; gi < g->gap.n; gi++, cell++) {
							double rate = (double)hits[cell] / g->trials;

							fprintf(md, " %.0f |", 100 * rate);
							if (g->gap.v[gi] >= 1 && g->amp.v[ai] >= 0.3 && rate < worst) {
								worst = rate;
								snprintf(worst_cell, sizeof(worst_cell),
									 "%.1f kHz, %d ch, contact %g ms, noise %g %%, amp %g, gap %g ms",
									 g->rate.v[ri] / 1000, g->chans[ci], g->contact.v[ti],
									 g->noise.v[ni] * 100, g->amp.v[ai], g->gap.v[gi]);
							}
						}
						fputc('\n', md);
					}
			fputc('\n', md);
		}
	/* the resolution limit: the shortest gap from which every cell of amp >= 0.3 detects 95 % */
	for (size_t ti = 0; ti < g->contact.n; ti++) {
		double l = gap_limit(g, hits, ti, -1);

		if (l < 0 || l > limit)
			limit = l < 0 ? INFINITY : l;
	}
	fprintf(md, "## False positives on clean hits\n\nClean hits per row: %d.\n\n"
		"| rate kHz | channels | contact ms | noise %% | flagged |\n|---|---|---|---|---|\n",
		g->clean);
	for (size_t ri = 0; ri < g->rate.n; ri++)
		for (size_t ci = 0; ci < g->nchans; ci++)
			for (size_t ti = 0; ti < g->clean_contact.n; ti++)
				for (size_t ni = 0; ni < g->noise.n; ni++) {
					int fp = 0;

					for (int t = 0; t < g->clean; t++)
						fp += judge(&rng, t, g->rate.v[ri], g->chans[ci],
							    g->clean_contact.v[ti] * 1e-3, 0, 0, g->noise.v[ni], &out);
					fprintf(md, "| %.1f | %d | %g | %g | %d |\n", g->rate.v[ri] / 1000,
						g->chans[ci], g->clean_contact.v[ti], g->noise.v[ni] * 100, fp);
					if (g->clean_contact.v[ti] <= QCMAP_MAX_CONTACT) {
						fp_total += fp;
						clean_total += g->clean;
					} else {
						fp_soft += fp;
						soft_total += g->clean;
					}
				}
	fprintf(md, "\n## Summary\n\n"
		"- Worst cell with gap >= 1 ms and amp >= 0.3: %.0f %% (%s).\n"
		"- False positives: %d of %d clean hits with contacts of 0.1 to 0.5 ms; %d of %d with "
		"1 ms contacts (softer than the tips the detector is made for).\n"
		"- Resolution limit: ", 100 * worst, worst_cell, fp_total, clean_total, fp_soft, soft_total);
	if (isinf(limit))
		fprintf(md, "no gap of the grid at which every cell with amp >= 0.3 detects 95 %%.\n");
	else
		fprintf(md, "every cell with amp >= 0.3 detects at least 95 %% from a gap of %g ms on.\n",
			limit);
	for (size_t ti = 0; ti < g->contact.n; ti++)	/* the same, tip by tip */
		fprintf(md, "  - contact %g ms: %s\n", g->contact.v[ti], tip_limit(g, hits, ti));
	if (check && (worst < 0.95 || fp_total > 0))
		bad = 1;
	free(hits);
	return bad;
}

int main(int argc, char **argv)
{
	struct grid g = {
		.gap = AX(full_gap), .amp = AX(full_amp), .contact = AX(full_contact),
		.noise = AX(full_noise), .rate = AX(full_rate), .chans = full_chans, .nchans = 2,
		.trials = 20, .clean = 60, .clean_contact = AX(clean_contacts),
	};
	static double one_noise, one_rate;
	const char *out = NULL;
	bool check = false;
	FILE *md;
	char *text = NULL;
	size_t len = 0;
	int rc;

	for (int i = 1; i < argc; i++) {
		if (!strcmp(argv[i], "--small")) {
			g.gap = (struct axis)AX(small_gap);
			g.amp = (struct axis)AX(small_amp);
			g.contact = (struct axis)AX(small_contact);
			g.noise = (struct axis)AX(small_noise);
			g.trials = 5;
			g.clean = 10;
		} else if (!strcmp(argv[i], "--trials") && i + 1 < argc) {
			g.trials = atoi(argv[++i]);
		} else if (!strcmp(argv[i], "--noise") && i + 1 < argc) {	/* one level, a fraction */
			one_noise = atof(argv[++i]);
			g.noise = (struct axis){ &one_noise, 1 };
		} else if (!strcmp(argv[i], "--rate") && i + 1 < argc) {	/* one rate [Hz] */
			one_rate = atof(argv[++i]);
			g.rate = (struct axis){ &one_rate, 1 };
		} else if (!strcmp(argv[i], "--check")) {
			check = true;
		} else if (!strcmp(argv[i], "-o") && i + 1 < argc) {
			out = argv[++i];
		} else {
			fprintf(stderr, "usage: qcmap [--small] [--trials N] [--noise FRACTION] [--rate HZ] "
				"[--check] [-o FILE.md]\n");
			return 2;
		}
	}
	if (g.trials < 1) {
		fprintf(stderr, "qcmap: --trials: at least 1\n");
		return 2;
	}
	work = malloc(sizeof(double) * qc_second_work_size(BLOCK, NCH_MAX, 25600));	/* 51.2 kHz: less */
	md = open_memstream(&text, &len);
	if (work == NULL || md == NULL)
		return 1;
	rc = run(&g, md, check);
	fclose(md);
	fputs(text, stdout);
	if (out) {
		FILE *f = fopen(out, "w");

		if (f == NULL || fputs(text, f) < 0 || fclose(f) != 0) {
			fprintf(stderr, "qcmap: %s: %s\n", out, strerror(errno));
			rc = 1;
		}
	}
	free(text);
	free(work);
	return rc;
}

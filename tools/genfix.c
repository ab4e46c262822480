/*
 * genfix.c - generate impact recordings from known modal parameters.
 *
 *   genfix -o DIR SPEC.fix...
 *
 * A spec (INI) names the file format, sample rate, channels, modes and hits;
 * see fixtures/README.md. Each mode m is a single-degree-of-freedom system
 *   x'' + 2 zeta w x' + w^2 x = R_mc f(t)
 * per channel c (R_mc: residue [1/kg]), discretised exactly for a force held
 * over each sample (zero-order hold); the channel's acceleration is the sum
 * of the modes' x''. The force is a half-sine pulse per hit (plus a second
 * pulse for a double hit). Gaussian noise from a seeded xorshift generator
 * is added in volts; PCM files clip at full scale, as an ADC does. The same
 * spec always gives the same file, bit for bit.
 */
#include "cfg.h"
#include "synth.h"

#include <errno.h>
#include <ini.h>
#include <math.h>
#include <sndfile.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAXM 32
#define MAXH 4096
#define MAXC 16

struct gch {
	char name[32];
	int index;
	int force;
	double sens;		/* mV/g or mV/N */
};

struct gmode {
	char id[32];
	double f, zeta;
	double res[MAXC];	/* residue per channel (by position in ch[]) */
};

struct ghit {
	char id[32];
	double t, force, width;	/* [s], [N], [s] */
	double second_delay, second_force;
};

struct spec {
	char path[1024];
	char output[256];
	char format[32];
	double rate, duration, range_v, noise_v;
	uint64_t seed;
	struct gch ch[MAXC];
	int nch;
	struct gmode m[MAXM];
	int nm;
	struct ghit h[MAXH];
	int nh;
};

static int find_ch(struct spec *s, const char *name)
{
	for (int i = 0; i < s->nch; i++)
		if (strcmp(s->ch[i].name, name) == 0)
			return i;
	return -1;
}

static int handler(void *user, const char *sec, const char *key, const char *val)
{
	struct spec *s = user;
	double v = strtod(val, NULL);

	if (strcmp(sec, "fixture") == 0) {
		if (!strcmp(key, "output"))
			snprintf(s->output, sizeof(s->output), "%s", val);
		else if (!strcmp(key, "format"))
			snprintf(s->format, sizeof(s->format), "%s", val);
		else if (!strcmp(key, "sample_rate"))
			s->rate = v;
		else if (!strcmp(key, "duration"))
			s->duration = v;
		else if (!strcmp(key, "range_v"))
			s->range_v = v;
		else if (!strcmp(key, "noise_v"))
			s->noise_v = v;
		else if (!strcmp(key, "seed"))
			s->seed = strtoull(val, NULL, 10);
		else
			return 0;
		return 1;
	}
	if (strncmp(sec, "channel ", 8) == 0) {
		int i = find_ch(s, sec + 8);

		if (i < 0) {
			if (s->nch == MAXC)
				return 0;
			i = s->nch++;
			snprintf(s->ch[i].name, sizeof(s->ch[i].name), "%s", sec + 8);
		}
		if (!strcmp(key, "index"))
			s->ch[i].index = (int)v;
		else if (!strcmp(key, "sensitivity_mv_g"))
			s->ch[i].sens = v;
		else if (!strcmp(key, "sensitivity_mv_n")) {
			s->ch[i].sens = v;
			s->ch[i].force = 1;
		} else
			return 0;
		return 1;
	}
	if (strncmp(sec, "mode ", 5) == 0) {
		struct gmode *m = s->nm ? &s->m[s->nm - 1] : NULL;
		int c;

		if (m == NULL || strcmp(m->id, sec + 5) != 0) {
			if (s->nm == MAXM)
				return 0;
			m = &s->m[s->nm++];
			snprintf(m->id, sizeof(m->id), "%s", sec + 5);
		}
		if (!strcmp(key, "frequency"))
			m->f = v;
		else if (!strcmp(key, "damping"))
			m->zeta = v;
		else if (!strcmp(key, "visible") || !strcmp(key, "predicted") ||
			 !strcmp(key, "offset_percent"))
			;	/* truth for the tests, not for the signal */
		else if ((c = find_ch(s, key)) >= 0)
			m->res[c] = v;
		else
			return 0;
		return 1;
	}
	if (strncmp(sec, "hit ", 4) == 0) {
		struct ghit *h = s->nh ? &s->h[s->nh - 1] : NULL;

		if (h == NULL || strcmp(h->id, sec + 4) != 0) {
			if (s->nh == MAXH)
				return 0;
			h = &s->h[s->nh++];
			snprintf(h->id, sizeof(h->id), "%s", sec + 4);
			h->width = 0.0002;
		}
		if (!strcmp(key, "time"))
			h->t = v;
		else if (!strcmp(key, "force"))
			h->force = v;
		else if (!strcmp(key, "width"))
			h->width = v;
		else if (!strcmp(key, "second_delay"))
			h->second_delay = v;
		else if (!strcmp(key, "second_force"))
			h->second_force = v;
		else if (!strcmp(key, "expect"))
			;	/* truth for the tests */
		else
			return 0;
		return 1;
	}
	return 0;
}

static int generate(const char *spec_path, const char *outdir)
{
	static struct spec s;
	char out[2048];
	SF_INFO info = { 0 };
	SNDFILE *sf;
	size_t n, nfile = 0;
	double *force, *acc;
	float *buf;
	struct synth_rng rng;
	int rc, pcm;

	memset(&s, 0, sizeof(s));
	s.range_v = 5;
	s.seed = 1;
	rc = ini_parse(spec_path, handler, &s);
	if (rc != 0) {
		fprintf(stderr, "genfix: %s:%d: bad entry\n", spec_path, rc);
		return 1;
	}
	if (s.output[0] == 0 || s.rate <= 0 || s.duration <= 0 || s.nch == 0) {
		fprintf(stderr, "genfix: %s: needs output, sample_rate, duration, channels\n", spec_path);
		return 1;
	}
	n = (size_t)llround(s.duration * s.rate);
	for (int i = 0; i < s.nch; i++)
		if ((size_t)s.ch[i].index + 1 > nfile)
			nfile = (size_t)s.ch[i].index + 1;
	force = calloc(n, sizeof(double));
	acc = calloc(n, sizeof(double));
	buf = calloc(n * nfile, sizeof(float));
	if (!force || !acc || !buf)
		return 1;
	for (int i = 0; i < s.nh; i++) {
		synth_pulse(force, n, s.rate, s.h[i].t, s.h[i].width, s.h[i].force);
		if (s.h[i].second_delay > 0)
			synth_pulse(force, n, s.rate, s.h[i].t + s.h[i].second_delay, s.h[i].width,
				  s.h[i].second_force);
	}
	if (!strcmp(s.format, "flac24"))
		info.format = SF_FORMAT_FLAC | SF_FORMAT_PCM_24;
	else if (!strcmp(s.format, "wav24"))
		info.format = SF_FORMAT_WAV | SF_FORMAT_PCM_24;
	else if (!strcmp(s.format, "wav16"))
		info.format = SF_FORMAT_WAV | SF_FORMAT_PCM_16;
	else if (!strcmp(s.format, "wavfloat"))
		info.format = SF_FORMAT_WAV | SF_FORMAT_FLOAT;
	else {
		fprintf(stderr, "genfix: %s: unknown format '%s'\n", spec_path, s.format);
		return 1;
	}
	pcm = strcmp(s.format, "wavfloat") != 0;
	synth_seed(&rng, s.seed);
	for (int c = 0; c < s.nch; c++) {
		struct cfg_channel cc = { .kind = s.ch[c].force ? CFG_CHAN_FORCE : CFG_CHAN_ACCEL,
					  .sensitivity = s.ch[c].sens };
		double upv = cfg_channel_units_per_volt(&cc);

		if (s.ch[c].force) {
			memcpy(acc, force, n * sizeof(double));
		} else {
			memset(acc, 0, n * sizeof(double));
			for (int m = 0; m < s.nm; m++)
				synth_mode(acc, force, n, s.rate, s.m[m].f, s.m[m].zeta, s.m[m].res[c]);
		}
		for (size_t k = 0; k < n; k++) {
			double volts = acc[k] / upv + s.noise_v * synth_gauss(&rng);
			double x = pcm ? volts / s.range_v : volts;

			if (pcm && x > 1.0)
				x = 1.0;	/* the ADC clips */
			if (pcm && x < -1.0)
				x = -1.0;
			buf[k * nfile + (size_t)s.ch[c].index] = (float)x;
		}
	}
	info.samplerate = (int)s.rate;
	info.channels = (int)nfile;
	snprintf(out, sizeof(out), "%s/%s", outdir, s.output);
	sf = sf_open(out, SFM_WRITE, &info);
	if (sf == NULL) {
		fprintf(stderr, "genfix: %s: %s\n", out, sf_strerror(NULL));
		return 1;
	}
	if (pcm) {
		/* full scale maps to +-1.0 exactly; clipped samples must stay at the extreme */
		sf_command(sf, SFC_SET_CLIPPING, NULL, SF_TRUE);
	}
	if (sf_writef_float(sf, buf, (sf_count_t)n) != (sf_count_t)n) {
		fprintf(stderr, "genfix: %s: %s\n", out, sf_strerror(sf));
		sf_close(sf);
		return 1;
	}
	sf_close(sf);
	printf("genfix: %s: %zu frames, %zu channels, %d modes, %d hits\n", out, n, nfile, s.nm, s.nh);
	free(force);
	free(acc);
	free(buf);
	return 0;
}

int main(int argc, char **argv)
{
	const char *outdir = ".";
	int i = 1, fail = 0;

	if (argc > 2 && strcmp(argv[1], "-o") == 0) {
		outdir = argv[2];
		i = 3;
	}
	if (i >= argc) {
		fprintf(stderr, "usage: genfix -o DIR SPEC.fix...\n");
		return 2;
	}
	for (; i < argc; i++)
		fail |= generate(argv[i], outdir);
	return fail;
}

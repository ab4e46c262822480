/*
 * model.c - the wheel model as text, and a run compared with it (see model.h).
 */
#include "model.h"
#include "cfg.h"
#include "json.h"
#include "log.h"
#include "match.h"
#include "quantity.h"
#include "store.h"
#include "text.h"
#include "wheel.h"

#include <complex.h>
#include <errno.h>
#include <math.h>
#include <stdbool.h>
#include <stdlib.h>
#include <string.h>

#define MODEL_MAX 1024

static const char *mode_label(const struct wheel_mode *m)
{
	if (!m->axial)
		return m->hub ? "ring+hub" : "ring";
	return m->torsion ? "torsion" : "bending";
}

/* ---- predictions --------------------------------------------------------- */

static void print_params_json(const struct wheel_params *p, FILE *o)
{
	/* the parameters as written; what is derived from them, to 6 digits */
	const struct { const char *key; double v; } given[] = {
		{ "radius", p->radius }, { "tread_width", p->tread_width },
		{ "tread_thickness", p->tread_thickness }, { "web_thickness", p->web_thickness },
		{ "youngs_modulus", p->youngs_modulus }, { "poisson_ratio", p->poisson_ratio },
		{ "density", p->density }, { "hub_mass", p->hub_mass }, { "loss_factor", p->loss_factor },
	};
	struct wheel_derived d;
	char buf[40];

	wheel_derive(p, &d);
	fputc('{', o);
	for (size_t i = 0; i < sizeof(given) / sizeof(given[0]); i++)
		fprintf(o, "\"%s\": %s, ", given[i].key, text_number(buf, sizeof(buf), given[i].v));
	fprintf(o, "\"modes\": %d, \"m_c\": %.6g, \"I_r\": %.6g, \"I_a\": %.6g, \"C_t\": %.6g, "
		   "\"M_c\": %.6g}", p->modes, d.m_c, d.I_r, d.I_a, d.C_t, d.M_c);
}

/* JSON lists of the radial and axial modes (the body of a prediction object). */
static void print_modes_json(const struct wheel_mode *m, int nm, FILE *o)
{
	int first = 1;

	fputs("\"radial\": [", o);
	for (int i = 0; i < nm; i++)
		if (!m[i].axial && !m[i].hub) {
			fprintf(o, "%s{\"n\": %d, \"frequency_hz\": %.4f}", first ? "" : ", ", m[i].n,
				m[i].frequency);
			first = 0;
		}
	fputs("], \"radial_hub\": ", o);
	for (int i = 0; i < nm; i++)
		if (m[i].hub)
			fprintf(o, "{\"n\": 1, \"frequency_hz\": %.4f}", m[i].frequency);
	fputs(", \"axial\": [", o);
	first = 1;
	for (int i = 0; i < nm; i++)
		if (m[i].axial) {
			fprintf(o, "%s{\"n\": %d, \"frequency_hz\": %.4f, \"branch\": \"%s\"}",
				first ? "" : ", ", m[i].n, m[i].frequency, mode_label(&m[i]));
			first = 0;
		}
	fputc(']', o);
}

/* A predicted mode as a row; a sweep's value first, named by the parameter swept. */
static const struct report_col mode_cols[] = {
	{ "value", REPORT_NUM, "%12.6g", NULL, NULL, 0 },
	{ "direction", REPORT_STR, "%-9s", NULL, NULL, 0 },
	{ "n", REPORT_INT, "%3lld", NULL, NULL, 0 },
	{ "branch", REPORT_STR, "%-9s", NULL, "model", 0 },
	{ "frequency_hz", REPORT_NUM, "%14.1f", "%.4f", "frequency [Hz]", 0 },
};

/* The modes m [nm] as rows; with the swept value first when swept. */
static void mode_rows(struct report_rows *r, bool swept, double value, const struct wheel_mode *m,
		      int nm)
{
	for (int i = 0; i < nm; i++) {
		struct report_val v[] = {
			REPORT_NUMV(value), REPORT_STRV(m[i].axial ? "axial" : "radial"),
			REPORT_INTV(m[i].n), REPORT_STRV(mode_label(&m[i])), REPORT_NUMV(m[i].frequency),
		};

		report_row(r, swept ? v : v + 1);
	}
}

int model_print_modes(const struct wheel_params *p, enum report_fmt fmt, FILE *out)
{
	struct wheel_mode m[MODEL_MAX];
	int nm = wheel_predict(p, m, MODEL_MAX);
	struct report_rows r;

	if (fmt == REPORT_JSON) {	/* the public document: modes by direction, and the parameters */
		fputc('{', out);
		print_modes_json(m, nm, out);
		fputs(", \"parameters\": ", out);
		print_params_json(p, out);
		fputs("}\n", out);
		return 0;
	}
	if (fmt == REPORT_TABLE)
		fprintf(out, "wheel: r %.4g m, tread %.4g x %.4g m, web %.4g m, E %.4g Pa, nu %.3g, "
			     "rho %.5g kg/m^3, hub %.4g kg\n\n", p->radius, p->tread_width,
			p->tread_thickness, p->web_thickness, p->youngs_modulus, p->poisson_ratio,
			p->density, p->hub_mass);
	report_rows_begin(&r, out, fmt, mode_cols + 1, REPORT_N(mode_cols) - 1);
	mode_rows(&r, false, NAN, m, nm);
	report_rows_end(&r, "no modes");
	return 0;
}

/* ---- receptance and sweeps ------------------------------------------------- */

static const struct report_col receptance_cols[] = {
	{ "frequency_hz", REPORT_NUM, "%12.4f", "%.4f", "frequency [Hz]", 0 },
	{ "magnitude", REPORT_NUM, "%16.9g", "%.9g", NULL, 0 },
	{ "phase_deg", REPORT_NUM, "%12.6f", "%.6f", "phase [deg]", 0 },
	{ "tread_only_magnitude", REPORT_NUM, "%20.9g", "%.9g", NULL, 0 },
	{ "tread_only_phase_deg", REPORT_NUM, "%20.6f", "%.6f", NULL, 0 },
};

int model_print_receptance(const struct wheel_params *p, int axial, double theta, double flo,
			   double fhi, double df, enum report_fmt fmt, FILE *out)
{
	struct report_rows r;
	int n = 0;

	if (!(flo > 0) || !(fhi > flo) || !(df > 0) || (fhi - flo) / df > 1e7)
		return -EINVAL;
	/* axial: the tread alone is the model; radial: with the hub, and the tread alone */
	report_rows_begin(&r, out, fmt, receptance_cols, axial ? 3 : 5);
	for (double f = flo; f <= fhi + 1e-9 * df; f = flo + df * ++n) {
		double complex a = axial ? wheel_axial_receptance(p, theta, f)
					 : wheel_radial_receptance(p, theta, f, 1);
		double complex t = axial ? 0 : wheel_radial_receptance(p, theta, f, 0);
		struct report_val v[] = {
			REPORT_NUMV(f), REPORT_NUMV(cabs(a)), REPORT_NUMV(carg(a) * 180 / M_PI),
			REPORT_NUMV(cabs(t)), REPORT_NUMV(carg(t) * 180 / M_PI),
		};

		report_row(&r, v);
	}
	report_rows_end(&r, NULL);
	return 0;
}

int model_print_sweep(const struct wheel_params *p, const char *key, double lo, double hi,
		      double step, enum report_fmt fmt, FILE *out)
{
	struct wheel_params q = *p;
	struct wheel_mode m[MODEL_MAX];
	struct report_col cols[REPORT_N(mode_cols)];
	struct report_rows r;
	int k = 0;

	if (wheel_set(&q, key, lo) < 0) {
		log_err("--sweep %s: not a [wheel] parameter (radius, tread_width, tread_thickness, "
			"web_thickness, youngs_modulus, poisson_ratio, density, hub_mass, loss_factor)", key);
		return -ENOENT;
	}
	if (!(step > 0) || !(hi >= lo) || (hi - lo) / step > 100000)
		return -EINVAL;
	memcpy(cols, mode_cols, sizeof(cols));
	cols[0].key = key;		/* the swept parameter names its column */
	if (fmt == REPORT_JSON)
		fputs("{\"parameter\": ", out), json_str(out, key), fputs(", \"sweep\": [", out);
	else
		report_rows_begin(&r, out, fmt, cols, REPORT_N(cols));
	for (double v = lo; v <= hi + 1e-9 * step; v = lo + step * ++k) {
		int nm;

		wheel_set(&q, key, v);
		nm = wheel_predict(&q, m, MODEL_MAX);
		if (fmt == REPORT_JSON) {
			fprintf(out, "%s{\"value\": %.10g, ", k ? ",\n " : "\n ", v);	/* lo + k step, its rounding hidden */
			print_modes_json(m, nm, out);
			fputc('}', out);
		} else {
			mode_rows(&r, true, v, m, nm);
		}
	}
	if (fmt == REPORT_JSON)
		fputs("\n]}\n", out);
	else
		report_rows_end(&r, NULL);
	return 0;
}

/* ---- a run against its predictions ------------------------------------- */

struct cmp {
	struct wheel_mode pred[MODEL_MAX];
	int np;
	double f[2][MODEL_MAX];		/* measured peaks: [0] radial channel, [1] axial */
	double zeta[2][MODEL_MAX];
	double level[2][MODEL_MAX];	/* the peaks' levels [dB], to tell whose mode it is */
	int nf[2];
	int have[2];			/* the run has a channel of that name */
	const char *chan;		/* peak iterator: the channel collected */
	int dir;
	/* the fitted modes, when the run has them: they stand in for the peaks */
	int nm;
	double mf[MODEL_MAX], mz[MODEL_MAX], mag[MODEL_MAX][2];	/* mag: shape on radial, axial */
	int mi[2][MODEL_MAX];		/* a direction's candidate -> mode index */
};

#define CMP_SHAPE 0.3	/* a mode is a direction's candidate with this much shape on its channel */
#define CMP_SAME 0.003	/* peaks this close (relative) on both channels are one mode */

static int take_mode(void *arg, const struct store_fit_mode *m)
{
	struct cmp *c = arg;

	if (c->nm == MODEL_MAX)
		return 0;
	c->mf[c->nm] = m->frequency_hz;
	c->mz[c->nm] = m->damping_ratio;
	c->mag[c->nm][0] = c->mag[c->nm][1] = 0;
	for (size_t i = 0; i < m->nshape; i++)
		for (int d = 0; d < 2; d++)
			if (strcmp(m->shape[i].channel, d ? "axial" : "radial") == 0)
				c->mag[c->nm][d] = m->shape[i].magnitude;
	c->nm++;
	return 0;
}

/*
 * Direction d's candidates from the modes: those with CMP_SHAPE of shape on
 * its channel, and more there than on the other (a radial mode seen on the
 * axial channel is not an axial candidate).
 */
static void mode_candidates(struct cmp *c, int d)
{
	c->nf[d] = 0;
	for (int i = 0; i < c->nm; i++)
		if (c->mag[i][d] >= CMP_SHAPE && c->mag[i][d] >= c->mag[i][1 - d]) {
			c->mi[d][c->nf[d]] = i;
			c->f[d][c->nf[d]] = c->mf[i];
			c->zeta[d][c->nf[d]++] = c->mz[i];
		}
}

static int take_pred(void *arg, const struct store_prediction *p)
{
	struct cmp *c = arg;

	if (c->np < MODEL_MAX)
		c->pred[c->np++] = (struct wheel_mode){ p->axial, p->n, p->hub, p->torsion,
							p->frequency_hz };
	return 0;
}

static int take_peak(void *arg, const struct store_peak *p)
{
	struct cmp *c = arg;
	int d = c->dir;

	if (!p->antiresonance && c->nf[d] < MODEL_MAX) {
		c->f[d][c->nf[d]] = p->frequency_hz;
		c->level[d][c->nf[d]] = p->level_db;
		c->zeta[d][c->nf[d]++] = p->damping_ratio;
	}
	return 0;
}

/*
 * A mode shows on both channels: its peak counts only for the direction
 * whose channel shows it more (a radial mode on the axial channel is no
 * axial candidate). Peaks CMP_SAME apart on both channels are one mode.
 */
static void keep_dominant_peaks(struct cmp *c)
{
	static double f[2][MODEL_MAX], z[2][MODEL_MAX];
	int n[2] = { 0, 0 };

	for (int d = 0; d < 2; d++)
		for (int i = 0; i < c->nf[d]; i++) {
			bool other = false;

			for (int k = 0; k < c->nf[1 - d] && !other; k++)
				other = fabs(c->f[1 - d][k] - c->f[d][i]) <= CMP_SAME * c->f[d][i] &&
					c->level[1 - d][k] > c->level[d][i];
			if (!other) {
				f[d][n[d]] = c->f[d][i];
				z[d][n[d]++] = c->zeta[d][i];
			}
		}
	for (int d = 0; d < 2; d++) {
		memcpy(c->f[d], f[d], sizeof(double) * (size_t)n[d]);
		memcpy(c->zeta[d], z[d], sizeof(double) * (size_t)n[d]);
		c->nf[d] = n[d];
	}
}

struct band_acc {
	const struct wheel_params *w;
	int axial;
	double lo[16], hi[16], sum[16];
	int n[16], nb;
};

static int take_line(void *arg, double f, double mag, double ph, double coh)
{
	struct band_acc *b = arg;

	(void)ph;
	(void)coh;
	for (int i = 0; i < b->nb; i++)
		if (f >= b->lo[i] && f < b->hi[i] && mag > 0) {
			double complex m = b->axial ? wheel_axial_receptance(b->w, 0, f)
						    : wheel_radial_receptance(b->w, 0, f, 1);

			b->sum[i] += 20 * log10(mag) - 20 * log10(cabs(m));
			b->n[i]++;
		}
	return 0;
}

/* One direction's pairing: its predictions (indices into cmp.pred) and their peaks. */
struct pairing {
	int np;
	int pidx[MODEL_MAX];		/* prediction -> index in cmp.pred */
	double pf[MODEL_MAX];		/* its frequency */
	int pm[MODEL_MAX];		/* prediction -> peak index, or -1 */
	int mp[MODEL_MAX];		/* peak -> prediction, or -1 */
};

static int pair_direction(struct cmp *c, int d, double tol, struct pairing *pr)
{
	pr->np = 0;
	for (int i = 0; i < c->np; i++)
		if (c->pred[i].axial == d) {
			pr->pidx[pr->np] = i;
			pr->pf[pr->np++] = c->pred[i].frequency;
		}
	return match_nearest(pr->pf, (size_t)pr->np, c->f[d], (size_t)c->nf[d], tol, pr->pm, pr->mp);
}

/* Octave bands (centres 125 Hz * 2^k), clipped to [flo, fhi]. */
static void octave_bands(struct band_acc *b, double flo, double fhi)
{
	b->nb = 0;
	for (double fc = 31.25; fc < 40000 && b->nb < 16; fc *= 2) {
		double lo = fmax(fc / M_SQRT2, flo), hi = fmin(fc * M_SQRT2, fhi);

		if (hi > lo) {
			b->lo[b->nb] = lo;
			b->hi[b->nb] = hi;
			b->sum[b->nb] = 0;
			b->n[b->nb++] = 0;
		}
	}
}

static const char *const dir_names[2] = { "radial", "axial" };

static const struct report_col cmp_cols[] = {
	{ "direction", REPORT_STR, "%-9s", NULL, NULL, 0 },
	{ "n", REPORT_INT, "%3lld", NULL, NULL, 0 },
	{ "model", REPORT_STR, "%-9s", NULL, NULL, 0 },
	{ "predicted_hz", REPORT_NUM, "%15.1f", "%.4f", "predicted [Hz]", 0 },
	{ "matched", REPORT_BOOL, "%s", NULL, NULL, REPORT_NO_TABLE },
	{ "measured_hz", REPORT_NUM, "%14.1f", "%.4f", "measured [Hz]", 0 },
	{ "deviation_percent", REPORT_NUM, "%+13.2f", "%.4f", "deviation [%]", 0 },
	{ "damping_ratio", REPORT_NUM, "%9.5f", "%.7g", "damping", 0 },
	{ "channel", REPORT_STR, "%s", NULL, NULL, REPORT_NO_TABLE },
	{ "unmatched", REPORT_STR, "  unmatched: %s", NULL, NULL, REPORT_NOTE },
};

static const struct report_col extra_cols[] = {
	{ "channel", REPORT_STR, "%-7s", NULL, NULL, 0 },
	{ "frequency_hz", REPORT_NUM, "%10.1f", "%.4f", "frequency [Hz]", 0 },
	{ "damping_ratio", REPORT_NUM, "%9.5f", "%.7g", "damping", 0 },
};

static const struct report_col band_cols[] = {
	{ "channel", REPORT_STR, "%-7s", NULL, NULL, 0 },
	{ "band_lo_hz", REPORT_NUM, "%7.0f", "%.4f", "from [Hz]", 0 },
	{ "band_hi_hz", REPORT_NUM, "%7.0f", "%.4f", "to [Hz]", 0 },
	{ "lines", REPORT_INT, "%5lld", NULL, NULL, 0 },
	{ "mean_difference_db", REPORT_NUM, "%+20.1f", "%.4f", "measured - model [dB]", 0 },
};

/* The predictions with the peaks paired to them. */
static void compare_modes(const struct cmp *c, const struct pairing *pr, struct report_rows *r)
{
	for (int d = 0; d < 2; d++)
		for (int i = 0; i < pr[d].np; i++) {
			const struct wheel_mode *m = &c->pred[pr[d].pidx[i]];
			int j = pr[d].pm[i];
			double f = j >= 0 ? c->f[d][j] : NAN;
			struct report_val v[] = {
				REPORT_STRV(dir_names[d]), REPORT_INTV(m->n), REPORT_STRV(mode_label(m)),
				REPORT_NUMV(m->frequency), REPORT_INTV(j >= 0), REPORT_NUMV(f),
				REPORT_NUMV(100 * (f - m->frequency) / m->frequency),
				REPORT_NUMV(j >= 0 ? c->zeta[d][j] : NAN),
				REPORT_STRV(c->have[d] ? dir_names[d] : NULL),
				REPORT_STRV(j >= 0 ? NULL : c->have[d] ? "no peak within the tolerance"
								       : "the run has no channel of this name"),
			};

			report_row(r, v);
		}
}

/* The measured peaks (or modes: each once, on its larger channel) no prediction explains. */
static void compare_extra(const struct cmp *c, const struct pairing *pr, struct report_rows *r)
{
	for (int i = 0; i < c->nm; i++) {
		int explained = 0, d = c->mag[i][1] > c->mag[i][0];

		for (int e = 0; e < 2; e++)
			for (int j = 0; j < c->nf[e]; j++)
				explained |= c->mi[e][j] == i && pr[e].mp[j] >= 0;
		if (!explained) {
			struct report_val v[] = {
				REPORT_STRV(dir_names[d]), REPORT_NUMV(c->mf[i]), REPORT_NUMV(c->mz[i]),
			};

			report_row(r, v);
		}
	}
	for (int d = 0; c->nm == 0 && d < 2; d++)
		for (int j = 0; j < c->nf[d]; j++)
			if (pr[d].mp[j] < 0) {
				struct report_val v[] = {
					REPORT_STRV(dir_names[d]), REPORT_NUMV(c->f[d][j]),
					REPORT_NUMV(c->zeta[d][j]),
				};

				report_row(r, v);
			}
}

/* The measured receptance against the model's, by octave. */
static void compare_bands(const struct band_acc *bands, struct report_rows *r)
{
	for (int d = 0; d < 2; d++)
		for (int i = 0; i < bands[d].nb; i++) {
			struct report_val v[] = {
				REPORT_STRV(dir_names[d]), REPORT_NUMV(bands[d].lo[i]),
				REPORT_NUMV(bands[d].hi[i]), REPORT_INTV(bands[d].n[i]),
				REPORT_NUMV(bands[d].n[i] ? bands[d].sum[i] / bands[d].n[i] : NAN),
			};

			report_row(r, v);
		}
}

/* The three lists: JSON keys, or table sections; CSV: the modes only. */
static void print_compare(const struct cmp *c, const struct pairing *pr,
			  const struct band_acc *bands, int64_t run, double tol, enum report_fmt fmt,
			  FILE *out)
{
	struct report_rows r;

	if (fmt == REPORT_JSON)
		fprintf(out, "{\"run\": %lld, \"tolerance_percent\": %.10g, \"measured\": \"%s\",\n"
			"\"modes\": ", (long long)run, 100 * tol, c->nm ? "modes" : "peaks");
	else if (fmt == REPORT_TABLE)
		fprintf(out, "run %lld against the wheel model (tolerance %.3g %%; measured: %s)\n\n",
			(long long)run, 100 * tol, c->nm ? "the fitted modes" : "the spectra's peaks");
	report_rows_begin(&r, out, fmt, cmp_cols, REPORT_N(cmp_cols));
	compare_modes(c, pr, &r);
	report_rows_end(&r, "no predictions");
	if (fmt == REPORT_CSV)
		return;
	fputs(fmt == REPORT_JSON ? ",\n\"unexplained\": "
	      : c->nm ? "\nfitted modes no prediction explains (axle, disc or coupled modes):\n"
		      : "\nmeasured peaks no prediction explains (axle, disc or coupled modes):\n", out);
	report_rows_begin(&r, out, fmt, extra_cols, REPORT_N(extra_cols));
	r.indent = "  ";
	compare_extra(c, pr, &r);
	report_rows_end(&r, "none");
	fputs(fmt == REPORT_JSON ? ",\n\"receptance\": "
	      : "\nreceptance, measured H1/(-w^2) against the model, by octave:\n", out);
	report_rows_begin(&r, out, fmt, band_cols, REPORT_N(band_cols));
	r.indent = "  ";
	compare_bands(bands, &r);
	report_rows_end(&r, "no receptance (the run has no force channel)");
	if (fmt == REPORT_JSON)
		fputs("}\n", out);
}

int model_compare(struct store *st, int64_t run, double tol, enum report_fmt fmt, FILE *out)
{
	const char *receptance = quantity_get(QUANTITY_RECEPTANCE_H1)->name;
	static struct cmp c;
	static struct pairing pr[2];
	static struct band_acc bands[2];
	static char text[16384];
	static struct cfg cfg;
	struct store_run r;
	struct store_channel ch[CFG_MAX_CHANNELS];
	int rc, nch, have_cfg;

	if ((rc = store_get_run(st, run, &r)) < 0)
		return rc;
	memset(&c, 0, sizeof(c));
	if ((rc = store_foreach_prediction(st, run, take_pred, &c)) < 0)
		return rc;
	if ((nch = store_get_channels(st, run, ch, CFG_MAX_CHANNELS)) < 0)
		return nch;
	/* the run's own [wheel] section, for the receptance curves */
	have_cfg = store_get_config(st, run, text, sizeof(text)) == 0 &&
		   cfg_load_text(&cfg, text, "the run's configuration") == 0;
	if ((rc = store_foreach_mode(st, run, take_mode, &c)) < 0)
		return rc;
	for (int d = 0; d < 2; d++) {	/* each direction's candidates */
		for (int i = 0; i < nch; i++)
			c.have[d] |= strcmp(ch[i].name, dir_names[d]) == 0;
		c.dir = d;
		if (c.nm > 0)
			mode_candidates(&c, d);
		else if (c.have[d] && (rc = store_foreach_peak(st, run, dir_names[d], take_peak, &c)) < 0)
			return rc;
	}
	if (c.nm == 0)
		keep_dominant_peaks(&c);
	for (int d = 0; d < 2; d++) {
		if ((rc = pair_direction(&c, d, tol, &pr[d])) < 0)
			return rc;
		bands[d].nb = 0;
		if (have_cfg && c.have[d] && store_has_spectrum(st, run, dir_names[d], receptance) == 1) {
			bands[d].w = &cfg.wheel;
			bands[d].axial = d;
			octave_bands(&bands[d], cfg.an.fmin, cfg.an.fmax);
			if ((rc = store_foreach_line(st, run, dir_names[d], receptance, cfg.an.fmin,
						     cfg.an.fmax, take_line, &bands[d])) < 0)
				return rc;
		}
	}
	print_compare(&c, pr, bands, run, tol, fmt, out);
	return 0;
}

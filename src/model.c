/*
 * model.c - the wheel model as text, and a run compared with it (see model.h).
 */
#include "model.h"
#include "cfg.h"
#include "json.h"
#include "log.h"
#include "match.h"
#include "store.h"
#include "wheel.h"

#include <complex.h>
#include <errno.h>
#include <math.h>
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
	struct wheel_derived d;

	wheel_derive(p, &d);
	fprintf(o, "{\"radius\": %.10g, \"tread_width\": %.10g, \"tread_thickness\": %.10g, "
		   "\"web_thickness\": %.10g, \"youngs_modulus\": %.10g, \"poisson_ratio\": %.10g, "
		   "\"density\": %.10g, \"hub_mass\": %.10g, \"loss_factor\": %.10g, \"modes\": %d, "
		   "\"m_c\": %.10g, \"I_r\": %.10g, \"I_a\": %.10g, \"C_t\": %.10g, \"M_c\": %.10g}",
		p->radius, p->tread_width, p->tread_thickness, p->web_thickness, p->youngs_modulus,
		p->poisson_ratio, p->density, p->hub_mass, p->loss_factor, p->modes, d.m_c, d.I_r,
		d.I_a, d.C_t, d.M_c);
}

/* JSON lists of the radial and axial modes (the body of a prediction object). */
static void print_modes_json(const struct wheel_mode *m, int nm, FILE *o)
{
	int first = 1;

	fputs("\"radial\": [", o);
	for (int i = 0; i < nm; i++)
		if (!m[i].axial && !m[i].hub) {
			fprintf(o, "%s{\"n\": %d, \"frequency_hz\": %.10g}", first ? "" : ", ", m[i].n,
				m[i].frequency);
			first = 0;
		}
	fputs("], \"radial_hub\": ", o);
	for (int i = 0; i < nm; i++)
		if (m[i].hub)
			fprintf(o, "{\"n\": 1, \"frequency_hz\": %.10g}", m[i].frequency);
	fputs(", \"axial\": [", o);
	first = 1;
	for (int i = 0; i < nm; i++)
		if (m[i].axial) {
			fprintf(o, "%s{\"n\": %d, \"frequency_hz\": %.10g, \"branch\": \"%s\"}",
				first ? "" : ", ", m[i].n, m[i].frequency, mode_label(&m[i]));
			first = 0;
		}
	fputc(']', o);
}

int model_print_modes(const struct wheel_params *p, enum report_fmt fmt, FILE *out)
{
	struct wheel_mode m[MODEL_MAX];
	int nm = wheel_predict(p, m, MODEL_MAX);

	if (fmt == REPORT_JSON) {
		fputc('{', out);
		print_modes_json(m, nm, out);
		fputs(", \"parameters\": ", out);
		print_params_json(p, out);
		fputs("}\n", out);
		return 0;
	}
	if (fmt == REPORT_CSV) {
		fputs("direction,n,branch,frequency_hz\n", out);
		for (int i = 0; i < nm; i++)
			fprintf(out, "%s,%d,%s,%.4f\n", m[i].axial ? "axial" : "radial", m[i].n,
				mode_label(&m[i]), m[i].frequency);
		return 0;
	}
	fprintf(out, "wheel: r %.4g m, tread %.4g x %.4g m, web %.4g m, E %.4g Pa, nu %.3g, "
		     "rho %.5g kg/m^3, hub %.4g kg\n\n", p->radius, p->tread_width, p->tread_thickness,
		p->web_thickness, p->youngs_modulus, p->poisson_ratio, p->density, p->hub_mass);
	fprintf(out, "%-9s  %3s  %-9s  %14s\n", "direction", "n", "model", "frequency [Hz]");
	for (int i = 0; i < nm; i++)
		fprintf(out, "%-9s  %3d  %-9s  %14.1f\n", m[i].axial ? "axial" : "radial", m[i].n,
			mode_label(&m[i]), m[i].frequency);
	return 0;
}

/* ---- receptance and sweeps ------------------------------------------------- */

int model_print_receptance(const struct wheel_params *p, int axial, double theta, double flo,
			   double fhi, double df, enum report_fmt fmt, FILE *out)
{
	int n = 0;

	if (!(flo > 0) || !(fhi > flo) || !(df > 0) || (fhi - flo) / df > 1e7)
		return -EINVAL;
	if (fmt == REPORT_JSON)
		fputc('[', out);
	else
		fputs(axial ? "frequency_hz,magnitude,phase_deg\n"
			    : "frequency_hz,magnitude,phase_deg,tread_only_magnitude,tread_only_phase_deg\n",
		      out);
	for (double f = flo; f <= fhi + 1e-9 * df; f = flo + df * ++n) {
		double complex a = axial ? wheel_axial_receptance(p, theta, f)
					 : wheel_radial_receptance(p, theta, f, 1);
		double complex t = axial ? 0 : wheel_radial_receptance(p, theta, f, 0);

		if (fmt == REPORT_JSON) {
			fprintf(out, "%s{\"frequency_hz\": %.10g, \"magnitude\": %.10g, \"phase_deg\": %.10g",
				n ? ",\n " : "\n ", f, cabs(a), carg(a) * 180 / M_PI);
			if (!axial)
				fprintf(out, ", \"tread_only_magnitude\": %.10g, \"tread_only_phase_deg\": %.10g",
					cabs(t), carg(t) * 180 / M_PI);
			fputc('}', out);
		} else if (axial) {
			fprintf(out, "%.6f,%.9g,%.6f\n", f, cabs(a), carg(a) * 180 / M_PI);
		} else {
			fprintf(out, "%.6f,%.9g,%.6f,%.9g,%.6f\n", f, cabs(a), carg(a) * 180 / M_PI,
				cabs(t), carg(t) * 180 / M_PI);
		}
	}
	if (fmt == REPORT_JSON)
		fputs("\n]\n", out);
	return 0;
}

int model_print_sweep(const struct wheel_params *p, const char *key, double lo, double hi,
		      double step, enum report_fmt fmt, FILE *out)
{
	struct wheel_params q = *p;
	struct wheel_mode m[MODEL_MAX];
	int k = 0;

	if (wheel_set(&q, key, lo) < 0) {
		log_err("--sweep %s: not a [wheel] parameter (radius, tread_width, tread_thickness, "
			"web_thickness, youngs_modulus, poisson_ratio, density, hub_mass, loss_factor)", key);
		return -ENOENT;
	}
	if (!(step > 0) || !(hi >= lo) || (hi - lo) / step > 100000)
		return -EINVAL;
	if (fmt == REPORT_JSON)
		fputs("{\"parameter\": ", out), json_str(out, key), fputs(", \"sweep\": [", out);
	else
		fprintf(out, "%s,direction,n,branch,frequency_hz\n", key);
	for (double v = lo; v <= hi + 1e-9 * step; v = lo + step * ++k) {
		int nm;

		wheel_set(&q, key, v);
		nm = wheel_predict(&q, m, MODEL_MAX);
		if (fmt == REPORT_JSON) {
			fprintf(out, "%s{\"value\": %.10g, ", k ? ",\n " : "\n ", v);
			print_modes_json(m, nm, out);
			fputc('}', out);
		} else {
			for (int i = 0; i < nm; i++)
				fprintf(out, "%.10g,%s,%d,%s,%.4f\n", v, m[i].axial ? "axial" : "radial", m[i].n,
					mode_label(&m[i]), m[i].frequency);
		}
	}
	if (fmt == REPORT_JSON)
		fputs("\n]}\n", out);
	return 0;
}

/* ---- a run against its predictions ------------------------------------- */

struct cmp {
	struct wheel_mode pred[MODEL_MAX];
	int np;
	double f[2][MODEL_MAX];		/* measured peaks: [0] radial channel, [1] axial */
	double zeta[2][MODEL_MAX];
	int nf[2];
	int have[2];			/* the run has a channel of that name */
	const char *chan;		/* peak iterator: the channel collected */
	int dir;
};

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
		c->zeta[d][c->nf[d]++] = p->damping_ratio;
	}
	return 0;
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

int model_compare(struct store *st, int64_t run, double tol, enum report_fmt fmt, FILE *out)
{
	static const char *const names[2] = { "radial", "axial" };
	static struct cmp c;
	static struct pairing pr[2];
	static struct band_acc bands[2];
	static char text[16384];
	static struct cfg cfg;
	struct store_run r;
	struct store_channel ch[32];
	int rc, nch, rows = 0, have_cfg;

	if ((rc = store_get_run(st, run, &r)) < 0) {
		if (rc == -ENOENT)
			log_err("no run %lld in the database", (long long)run);
		return rc;
	}
	memset(&c, 0, sizeof(c));
	if ((rc = store_foreach_prediction(st, run, take_pred, &c)) < 0)
		return rc;
	if ((nch = store_get_channels(st, run, ch, 32)) < 0)
		return nch;
	/* the run's own [wheel] section, for the receptance curves */
	have_cfg = store_get_config(st, run, text, sizeof(text)) == 0 &&
		   cfg_load_text(&cfg, text, "the run's configuration") == 0;
	for (int d = 0; d < 2; d++) {
		for (int i = 0; i < nch; i++)
			c.have[d] |= strcmp(ch[i].name, names[d]) == 0;
		c.dir = d;
		if (c.have[d] && (rc = store_foreach_peak(st, run, names[d], take_peak, &c)) < 0)
			return rc;
		if ((rc = pair_direction(&c, d, tol, &pr[d])) < 0)
			return rc;
		bands[d].nb = 0;
		if (have_cfg && c.have[d] &&
		    store_has_spectrum(st, run, names[d], "receptance_h1") == 1) {
			bands[d].w = &cfg.wheel;
			bands[d].axial = d;
			octave_bands(&bands[d], cfg.an.fmin, cfg.an.fmax);
			if ((rc = store_foreach_line(st, run, names[d], "receptance_h1", cfg.an.fmin,
						     cfg.an.fmax, take_line, &bands[d])) < 0)
				return rc;
		}
	}

	if (fmt == REPORT_JSON) {
		fprintf(out, "{\"run\": %lld, \"tolerance_percent\": %.10g,\n\"modes\": [",
			(long long)run, 100 * tol);
		for (int d = 0; d < 2; d++)
			for (int i = 0; i < pr[d].np; i++) {
				const struct wheel_mode *m = &c.pred[pr[d].pidx[i]];
				int j = pr[d].pm[i];

				fprintf(out, "%s{\"direction\": \"%s\", \"n\": %d, \"model\": \"%s\", ",
					rows++ ? ",\n " : "\n ", names[d], m->n, mode_label(m));
				if (m->axial)
					fprintf(out, "\"branch\": \"%s\", ", mode_label(m));
				fprintf(out, "\"predicted_hz\": %.10g, \"matched\": %s, \"measured_hz\": ",
					m->frequency, j >= 0 ? "true" : "false");
				json_num(out, j >= 0 ? c.f[d][j] : NAN);
				fputs(", \"deviation_percent\": ", out);
				json_num(out, j >= 0 ? 100 * (c.f[d][j] - m->frequency) / m->frequency : NAN);
				fputs(", \"damping_ratio\": ", out);
				json_num(out, j >= 0 ? c.zeta[d][j] : NAN);
				fputs(", \"channel\": ", out);
				json_str_or_null(out, c.have[d] ? names[d] : NULL);
				fputc('}', out);
			}
		fputs("\n],\n\"unexplained\": [", out);
		rows = 0;
		for (int d = 0; d < 2; d++)
			for (int j = 0; j < c.nf[d]; j++)
				if (pr[d].mp[j] < 0) {
					fprintf(out, "%s{\"channel\": \"%s\", \"frequency_hz\": %.10g, "
						     "\"damping_ratio\": ", rows++ ? ",\n " : "\n ", names[d],
						c.f[d][j]);
					json_num(out, c.zeta[d][j]);
					fputc('}', out);
				}
		fputs("\n],\n\"receptance\": [", out);
		rows = 0;
		for (int d = 0; d < 2; d++)
			for (int i = 0; i < bands[d].nb; i++) {
				fprintf(out, "%s{\"channel\": \"%s\", \"band_lo_hz\": %.10g, \"band_hi_hz\": "
					     "%.10g, \"lines\": %d, \"mean_difference_db\": ",
					rows++ ? ",\n " : "\n ", names[d], bands[d].lo[i], bands[d].hi[i],
					bands[d].n[i]);
				json_num(out, bands[d].n[i] ? bands[d].sum[i] / bands[d].n[i] : NAN);
				fputc('}', out);
			}
		fputs("\n]}\n", out);
		return 0;
	}

	if (fmt == REPORT_CSV) {	/* the modes; unexplained peaks as rows without a prediction */
		fputs("direction,n,model,predicted_hz,measured_hz,deviation_percent,damping_ratio\n", out);
		for (int d = 0; d < 2; d++) {
			for (int i = 0; i < pr[d].np; i++) {
				const struct wheel_mode *m = &c.pred[pr[d].pidx[i]];
				int j = pr[d].pm[i];

				fprintf(out, "%s,%d,%s,%.4f,", names[d], m->n, mode_label(m), m->frequency);
				if (j >= 0) {
					fprintf(out, "%.4f,%.4f,", c.f[d][j],
						100 * (c.f[d][j] - m->frequency) / m->frequency);
					if (isfinite(c.zeta[d][j]))
						fprintf(out, "%.6f", c.zeta[d][j]);
				} else {
					fputs(",,", out);
				}
				fputc('\n', out);
			}
			for (int j = 0; j < c.nf[d]; j++)
				if (pr[d].mp[j] < 0)
					fprintf(out, "%s,,,,%.4f,,\n", names[d], c.f[d][j]);
		}
		return 0;
	}
	fprintf(out, "run %lld against the wheel model (tolerance %.3g %%)\n\n", (long long)run,
		100 * tol);
	fprintf(out, "%-9s  %3s  %-9s  %15s  %14s  %13s  %9s\n", "direction", "n", "model",
		"predicted [Hz]", "measured [Hz]", "deviation [%]", "damping");
	for (int d = 0; d < 2; d++)
		for (int i = 0; i < pr[d].np; i++) {
			const struct wheel_mode *m = &c.pred[pr[d].pidx[i]];
			int j = pr[d].pm[i];

			fprintf(out, "%-9s  %3d  %-9s  %15.1f  ", names[d], m->n, mode_label(m), m->frequency);
			if (j < 0)
				fprintf(out, "%s\n", c.have[d] ? "unmatched: no peak within the tolerance"
							   : "unmatched: the run has no channel of this name");
			else if (isfinite(c.zeta[d][j]))
				fprintf(out, "%14.1f  %+13.2f  %9.5f\n", c.f[d][j],
					100 * (c.f[d][j] - m->frequency) / m->frequency, c.zeta[d][j]);
			else
				fprintf(out, "%14.1f  %+13.2f  %9s\n", c.f[d][j],
					100 * (c.f[d][j] - m->frequency) / m->frequency, "-");
		}
	fputs("\nmeasured peaks no prediction explains (axle, disc or coupled modes):\n", out);
	rows = 0;
	for (int d = 0; d < 2; d++)
		for (int j = 0; j < c.nf[d]; j++)
			if (pr[d].mp[j] < 0) {
				fprintf(out, "  %-7s %10.1f Hz\n", names[d], c.f[d][j]);
				rows++;
			}
	if (rows == 0)
		fputs("  none\n", out);
	for (int d = 0; d < 2; d++) {
		if (bands[d].nb == 0)
			continue;
		fprintf(out, "\n%s receptance, measured H1/(-w^2) against the model, by octave:\n",
			names[d]);
		for (int i = 0; i < bands[d].nb; i++) {
			fprintf(out, "  %7.0f - %7.0f Hz  ", bands[d].lo[i], bands[d].hi[i]);
			if (bands[d].n[i])
				fprintf(out, "%+7.1f dB  (%d lines)\n", bands[d].sum[i] / bands[d].n[i],
					bands[d].n[i]);
			else
				fputs("no lines\n", out);
		}
	}
	return 0;
}

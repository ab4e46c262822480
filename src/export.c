/*
 * export.c - a stored run's spectra as UFF 58, CSV or JSON (see export.h).
 *
 * UFF 58 records, as the format defines them (ASCII, even abscissa):
 *   -1 / 58 / five 80-character ID lines /
 *   R6  I5,I10,I5,I10,1X,10A1,I10,I4,1X,10A1,I10,I4  function type and id, version,
 *       load case, response entity, node, direction, reference entity, node, direction
 *   R7  3I10,3E13.5      ordinate data type, points, spacing, x min, x increment, z
 *   R8-R11 I10,3I5,2(1X,20A1)  abscissa, ordinate numerator, denominator and z-axis
 *       characteristics: specific data type, length, force and temperature
 *       unit exponents, axis label, units label
 *   R12 4E20.12 per line: values, real and imaginary parts in turn for complex
 *   -1
 */
#include "export.h"
#include "vec.h"
#include "cfg.h"
#include "json.h"
#include "log.h"
#include "outfile.h"
#include "quantity.h"
#include "report.h"
#include "store.h"

#include <complex.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* UFF specific data types (R8-R11 F1) */
#define UFF_UNKNOWN 0
#define UFF_FORCE 13
#define UFF_FREQUENCY 18

struct series {
	char channel[64], quantity[64], unit[32];
	const struct quantity *q;	/* NULL: a quantity this program does not know */
	double df;
	size_t n, cap;
	double *f, *mag, *ph, *coh;
};

struct exp_ctx {
	struct store *st;
	int64_t run;
	enum export_fmt fmt;
	FILE *out;
	struct store_run r;
	struct store_channel ch[CFG_MAX_CHANNELS];
	int nch;
	int count;			/* datasets / spectra written */
	struct series s;
	struct report_rows rows;	/* CSV: every line of every spectrum */
};

static int take_line(void *arg, double f, double mag, double ph, double coh)
{
	struct series *s = arg;
	double **const cols[] = { &s->f, &s->mag, &s->ph, &s->coh };

	if (vec_grow_columns(cols, 4, &s->cap, s->n, 8192) < 0)
		return -ENOMEM;
	s->f[s->n] = f;
	s->mag[s->n] = mag;
	s->ph[s->n] = ph;
	s->coh[s->n++] = coh;
	return 0;
}

static const struct store_channel *find_channel(const struct exp_ctx *c, const char *name)
{
	for (int i = 0; i < c->nch; i++)
		if (strcmp(c->ch[i].name, name) == 0)
			return &c->ch[i];
	return NULL;
}

static const struct store_channel *force_channel(const struct exp_ctx *c)
{
	for (int i = 0; i < c->nch; i++)
		if (c->ch[i].force)
			return &c->ch[i];
	return NULL;
}

/* Node and direction of a channel: its column + 1; radial +Z, axial +Y, else scalar. */
static void node_dir(const struct store_channel *ch, int *node, int *dir)
{
	*node = ch ? ch->file_index + 1 : 0;
	*dir = 0;
	if (ch && strcmp(ch->name, "radial") == 0)
		*dir = 3;
	else if (ch && strcmp(ch->name, "axial") == 0)
		*dir = 2;
	else if (ch && ch->force)
		*dir = 3;		/* the hammer strikes the tread radially */
}

static void uff_axis(FILE *o, int type, int len_exp, int force_exp, const char *label,
		     const char *units)
{
	fprintf(o, "%10d%5d%5d%5d %-20.20s %-20.20s\n", type, len_exp, force_exp, 0, label, units);
}

/* ISO 8601 UTC to the UFF date line's DD-MMM-YY HH:MM:SS. */
static void uff_date(const char *iso, char *out, size_t len)
{
	static const char *const mon[12] = { "JAN", "FEB", "MAR", "APR", "MAY", "JUN",
					     "JUL", "AUG", "SEP", "OCT", "NOV", "DEC" };
	int y, m, d, hh, mm, ss;

	if (sscanf(iso, "%d-%d-%dT%d:%d:%d", &y, &m, &d, &hh, &mm, &ss) == 6 && m >= 1 && m <= 12)
		snprintf(out, len, "%02d-%s-%02d %02d:%02d:%02d", d % 100, mon[m - 1], y % 100, hh % 100,
			 mm % 100, ss % 100);
	else
		snprintf(out, len, "NONE");
}

/* One dataset 58. kind: 4 FRF (complex), 12 spectrum (magnitude), 6 coherence. */
static void uff_dataset(struct exp_ctx *c, int func, const char *what)
{
	const struct series *s = &c->s;
	const struct store_channel *rsp = find_channel(c, s->channel), *ref = force_channel(c);
	int rnode, rdir, fnode = 0, fdir = 0, complex_ = func == 4;
	/* the numerator as the quantity table has it: m/s^2, m or N */
	int num_type = s->q->uff_ordinate, num_force = num_type == UFF_FORCE;
	int num_len = num_force ? 0 : 1;
	int den_type = UFF_UNKNOWN, den_force = 0;
	const char *num_label = s->q->uff_label, *num_units = s->q->uff_units, *den_label = "NONE",
		   *den_units = "NONE";
	char date[32];
	FILE *o = c->out;
	size_t col = 0;

	node_dir(rsp, &rnode, &rdir);
	if (func == 4)
		node_dir(ref, &fnode, &fdir);
	if (func == 6) {
		num_type = UFF_UNKNOWN;
		num_len = 0;
		num_label = "Coherence";
		num_units = "NONE";
	}
	if (func == 4) {
		den_type = UFF_FORCE;
		den_force = 1;
		den_label = "Force";
		den_units = "N";
	}
	uff_date(c->r.started_at, date, sizeof(date));
	fprintf(o, "%6d\n%6d%74s\n", -1, 58, "");
	/* the five ID lines: one line each, whatever bytes the strings hold */
	report_text(o, "%-80.80s\n", what);
	{
		char id2[128];

		snprintf(id2, sizeof(id2), "wheel %.30s channel %.20s run %lld",
			 c->r.wheel[0] ? c->r.wheel : "-", s->channel, (long long)c->run);
		report_text(o, "%-80.80s\n", id2);
	}
	report_text(o, "%-80.80s\n", date);
	report_text(o, "%-80.80s\n", c->r.source);
	report_text(o, "%-80.80s\n", c->r.program_version);
	fprintf(o, "%5d%10d%5d%10d %-10.10s%10d%4d %-10.10s%10d%4d\n", func, c->count + 1, 1, 0,
		s->channel, rnode, rdir, ref && func == 4 ? ref->name : "NONE", fnode, fdir);
	fprintf(o, "%10d%10zu%10d%13.5E%13.5E%13.5E\n", complex_ ? 6 : 4, s->n, 1, s->f[0], s->df, 0.0);
	uff_axis(o, UFF_FREQUENCY, 0, 0, "Frequency", "Hz");
	uff_axis(o, num_type, num_len, num_force, num_label, num_units);
	uff_axis(o, den_type, 0, den_force, den_label, den_units);
	uff_axis(o, UFF_UNKNOWN, 0, 0, "NONE", "NONE");
	for (size_t k = 0; k < s->n; k++) {
		double v[2];
		int nv = 1;

		if (complex_) {
			double complex h = s->mag[k] * cexp(I * s->ph[k] * M_PI / 180.0);

			v[0] = creal(h);
			v[1] = cimag(h);
			nv = 2;
		} else {
			v[0] = func == 6 ? s->coh[k] : s->mag[k];
		}
		for (int i = 0; i < nv; i++) {
			fprintf(o, "%20.12E", isfinite(v[i]) ? v[i] : 0.0);
			if (++col == 4) {
				fputc('\n', o);
				col = 0;
			}
		}
	}
	if (col)
		fputc('\n', o);
	fprintf(o, "%6d\n", -1);
	c->count++;
}

static const struct report_col line_cols[] = {
	{ "channel", REPORT_STR, "%s", NULL, NULL, 0 },
	{ "quantity", REPORT_STR, "%s", NULL, NULL, 0 },
	{ "unit", REPORT_STR, "%s", NULL, NULL, 0 },
	{ "frequency_hz", REPORT_NUM, "%.4f", "%.4f", NULL, 0 },
	{ "magnitude", REPORT_NUM, "%.12g", "%.12g", NULL, 0 },
	{ "phase_deg", REPORT_NUM, "%.9g", "%.9g", NULL, 0 },
	{ "coherence", REPORT_NUM, "%.9g", "%.9g", NULL, 0 },
};

static void csv_series(struct exp_ctx *c)
{
	const struct series *s = &c->s;

	for (size_t k = 0; k < s->n; k++) {
		struct report_val v[] = {
			REPORT_STRV(s->channel), REPORT_STRV(s->quantity), REPORT_STRV(s->unit),
			REPORT_NUMV(s->f[k]), REPORT_NUMV(s->mag[k]), REPORT_NUMV(s->ph[k]),
			REPORT_NUMV(s->coh[k]),
		};

		report_row(&c->rows, v);
	}
	c->count++;
}

static void json_array(FILE *o, const char *key, const double *v, size_t n)
{
	fprintf(o, ", \"%s\": [", key);
	for (size_t k = 0; k < n; k++) {
		if (k)
			fputc(',', o);
		if (isfinite(v[k]))
			fprintf(o, "%.12g", v[k]);
		else
			fputs("null", o);
	}
	fputc(']', o);
}

static void json_series(struct exp_ctx *c)
{
	const struct series *s = &c->s;
	FILE *o = c->out;

	fputs(c->count ? ",\n {\"channel\": " : "\n {\"channel\": ", o);
	json_str(o, s->channel);
	fputs(", \"quantity\": ", o);
	json_str(o, s->quantity);
	fputs(", \"unit\": ", o);
	json_str(o, s->unit);
	fprintf(o, ", \"df_hz\": %.12g", s->df);
	json_array(o, "frequency_hz", s->f, s->n);
	json_array(o, "magnitude", s->mag, s->n);
	json_array(o, "phase_deg", s->ph, s->n);
	json_array(o, "coherence", s->coh, s->n);
	fputc('}', o);
	c->count++;
}

/* Start collecting the lines of one spectrum. */
static void series_reset(struct series *s, const char *channel, const char *quantity,
			 const char *unit, double df)
{
	snprintf(s->channel, sizeof(s->channel), "%s", channel);
	snprintf(s->quantity, sizeof(s->quantity), "%s", quantity);
	snprintf(s->unit, sizeof(s->unit), "%s", unit);
	s->q = quantity_find(quantity);
	s->df = df;
	s->n = 0;
}

/* Spectrum headers of the run, collected first (the iterator holds its statement). */
struct headers {
	size_t n, cap;
	struct header {
		char channel[64], quantity[64], unit[32];
		double df;
	} *h;
};

static int take_header(void *arg, const char *channel, const char *quantity, const char *unit,
		       double df)
{
	struct headers *h = arg;
	struct header *e;

	if (vec_grow(&h->h, &h->cap, h->n, sizeof(*h->h), 64) < 0)
		return -ENOMEM;
	e = &h->h[h->n++];
	snprintf(e->channel, sizeof(e->channel), "%s", channel);
	snprintf(e->quantity, sizeof(e->quantity), "%s", quantity);
	snprintf(e->unit, sizeof(e->unit), "%s", unit);
	e->df = df;
	return 0;
}

/* ---- UFF 55: the fitted modes ------------------------------------------ */

/*
 * One dataset 55 per mode: complex eigenvalue, first order (analysis type
 * 3), the shape as complex 3-DOF translations (data characteristic 2,
 * displacement, complex), at each channel's node and direction (as in the
 * UFF 58 records: the channel's column + 1; radial +Z, axial +Y). Modal A
 * and B are not known (the shapes are normalised): written as 0.
 */
static int uff55_mode(void *arg, const struct store_fit_mode *m)
{
	struct exp_ctx *c = arg;
	FILE *o = c->out;
	double w = 2 * M_PI * m->frequency_hz, z = m->damping_ratio;
	char id[128], date[32];

	fprintf(o, "%6d\n%6d%74s\n", -1, 55, "");
	snprintf(id, sizeof(id), "mode %d: %.6g Hz, damping %.6g (impactd, from %s)", m->n,
		 m->frequency_hz, z, m->source);
	report_text(o, "%-80.80s\n", id);
	snprintf(id, sizeof(id), "wheel %.30s run %lld", c->r.wheel[0] ? c->r.wheel : "-",
		 (long long)c->run);
	report_text(o, "%-80.80s\n", id);
	uff_date(c->r.started_at, date, sizeof(date));
	report_text(o, "%-80.80s\n", date);
	report_text(o, "%-80.80s\n", c->r.source);
	report_text(o, "%-80.80s\n", c->r.program_version);
	fprintf(o, "%10d%10d%10d%10d%10d%10d\n", 1, 3, 2, 8, 5, 3);
	fprintf(o, "%10d%10d%10d%10d\n", 2, 6, 1, m->n);
	fprintf(o, "%13.5E%13.5E%13.5E%13.5E%13.5E%13.5E\n", -z * w, w * sqrt(1 - z * z), 0.0, 0.0,
		0.0, 0.0);
	for (size_t i = 0; i < m->nshape; i++) {
		const struct store_channel *ch = find_channel(c, m->shape[i].channel);
		double complex v = m->shape[i].magnitude * cexp(I * m->shape[i].phase_deg * M_PI / 180);
		double comp[6] = { 0 };
		int node, d;

		node_dir(ch, &node, &d);
		if (d < 1)
			d = 3;		/* a channel of no known direction: along z */
		comp[2 * (d - 1)] = creal(v);
		comp[2 * (d - 1) + 1] = cimag(v);
		fprintf(o, "%10d\n", node);
		fprintf(o, "%13.5E%13.5E%13.5E%13.5E%13.5E%13.5E\n", comp[0], comp[1], comp[2], comp[3],
			comp[4], comp[5]);
	}
	fprintf(o, "%6d\n", -1);
	c->count++;
	return 0;
}

int export_parse_format(const char *name, enum export_fmt *fmt)
{
	if (strcmp(name, "uff58") == 0)
		*fmt = EXPORT_UFF58;
	else if (strcmp(name, "uff55") == 0)
		*fmt = EXPORT_UFF55;
	else if (strcmp(name, "csv") == 0)
		*fmt = EXPORT_CSV;
	else if (strcmp(name, "json") == 0)
		*fmt = EXPORT_JSON;
	else
		return -EINVAL;
	return 0;
}

/* Every spectrum of h, each read whole, written in c's format. 0 or a negative errno. */
static int write_spectra(struct exp_ctx *c, const struct headers *h)
{
	struct series *s = &c->s;
	char what[160];
	int rc = 0;

	if (c->fmt == EXPORT_JSON) {
		fprintf(c->out, "{\"run\": %lld, \"wheel\": ", (long long)c->run);
		json_str(c->out, c->r.wheel);
		fputs(", \"source\": ", c->out);
		json_str(c->out, c->r.source);
		fputs(", \"started_at\": ", c->out);
		json_str(c->out, c->r.started_at);
		fputs(", \"spectra\": [", c->out);
	} else if (c->fmt == EXPORT_CSV) {
		report_rows_begin(&c->rows, c->out, REPORT_CSV, line_cols, REPORT_N(line_cols));
	}
	for (size_t i = 0; i < h->n && rc == 0; i++) {
		series_reset(s, h->h[i].channel, h->h[i].quantity, h->h[i].unit, h->h[i].df);
		if ((rc = store_foreach_line(c->st, c->run, s->channel, s->quantity, 0, INFINITY,
					     take_line, s)) < 0 || s->n == 0)
			continue;
		if (c->fmt == EXPORT_CSV) {
			csv_series(c);
		} else if (c->fmt == EXPORT_JSON) {
			json_series(c);
		} else if (s->q) {
			snprintf(what, sizeof(what), "%s %s (impactd)", s->channel, s->quantity);
			uff_dataset(c, s->q->uff_function, what);
			if (s->q->id == QUANTITY_ACCELERANCE_H1) {
				snprintf(what, sizeof(what), "%s coherence (impactd)", s->channel);
				uff_dataset(c, 6, what);
			}
		}
	}
	if (c->fmt == EXPORT_JSON)
		fputs("\n]}\n", c->out);
	return rc;
}

int export_run(struct store *st, int64_t run, enum export_fmt fmt, const char *path)
{
	static struct exp_ctx c;
	static struct outfile of;
	struct headers h = { 0 };
	int rc;

	memset(&c, 0, sizeof(c));
	c.st = st;
	c.run = run;
	c.fmt = fmt;
	if ((rc = store_get_run(st, run, &c.r)) < 0)
		return rc;
	if ((c.nch = store_get_channels(st, run, c.ch, CFG_MAX_CHANNELS)) < 0)
		return c.nch;
	if (fmt == EXPORT_UFF55) {
		if ((rc = outfile_open(&of, path, "")) < 0)
			goto out;
		c.out = of.f;
		if ((rc = store_foreach_mode(st, run, uff55_mode, &c)) == 0 && c.count == 0) {
			log_err("run %lld has no fitted modes to export (impactctl reprocess fits a run "
				"stored before)", (long long)run);
			rc = -ENOENT;
		}
		goto written;
	}
	if ((rc = store_foreach_spectrum(st, run, take_header, &h)) < 0)
		goto out;
	if (h.n == 0) {
		log_err("run %lld has no spectra to export (no accepted hit)", (long long)run);
		rc = -ENOENT;
		goto out;
	}
	if ((rc = outfile_open(&of, path, "")) < 0)
		goto out;
	c.out = of.f;
	rc = write_spectra(&c, &h);
	free(c.s.f);
	free(c.s.mag);
	free(c.s.ph);
	free(c.s.coh);
written:
	if ((fflush(c.out) != 0 || ferror(c.out)) && rc == 0) {
		rc = -EIO;
		log_err("%s: cannot write: %s", path, strerror(errno));
	}
	if (outfile_close(&of, rc == 0) < 0 && rc == 0)
		rc = -EIO;
out:
	free(h.h);
	return rc;
}

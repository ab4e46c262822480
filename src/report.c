/*
 * report.c - stored runs as tables, JSON or CSV (see report.h).
 */
#include "report.h"
#include "json.h"
#include "log.h"
#include "cfg.h"
#include "quantity.h"
#include "store.h"
#include "text.h"

#include <errno.h>
#include <math.h>
#include <stdbool.h>
#include <stdlib.h>
#include <string.h>

/* ---- the renderer ----------------------------------------------------- */

/* The field width of a printf format ("%-10s": -10, "%10.2f": 10, "%.3f": 0). */
static int width(const char *fmt)
{
	const char *p = strchr(fmt, '%');
	int sign = 1, w = 0;

	if (p == NULL)
		return 0;
	for (p++; *p == '-' || *p == '+' || *p == ' '; p++)
		if (*p == '-')
			sign = -1;
	for (; *p >= '0' && *p <= '9'; p++)
		w = 10 * w + (*p - '0');
	return sign * w;
}

void report_text(FILE *out, const char *fmt, const char *s)
{
	char buf[2048];

	snprintf(buf, sizeof(buf), "%s", s);
	text_scrub(buf, strlen(buf));
	fprintf(out, fmt, buf);
}

/* A CSV field: quoted, with quotes doubled, when it holds a comma, a quote or a line break. */
static void csv_str(FILE *out, const char *s)
{
	if (strpbrk(s, ",\"\r\n") == NULL) {
		fputs(s, out);
		return;
	}
	fputc('"', out);
	for (; *s; s++) {
		if (*s == '"')
			fputc('"', out);
		fputc(*s, out);
	}
	fputc('"', out);
}

static bool is_null(const struct report_col *c, const struct report_val *v)
{
	return v->null || (c->type == REPORT_STR ? v->s == NULL
			   : c->type == REPORT_NUM ? !isfinite(v->d) : false);
}

static bool in_table(const struct report_col *c)
{
	return !(c->flags & (REPORT_NOTE | REPORT_NO_TABLE));
}

/* A table column's width: its format's, or its header's when wider; < 0: left-aligned. */
static int col_width(const struct report_col *c)
{
	const char *pct = strchr(c->table, '%');
	int w = width(c->table), h = (int)strlen(c->head ? c->head : c->key);
	bool left = (pct && pct[1] == '-') || (w == 0 && c->type == REPORT_STR);

	w = abs(w) > h ? abs(w) : h;
	return left ? -w : w;
}

/* A cell as its format writes it, into buf [size: len]. */
static void cell_text(const struct report_col *c, const struct report_val *v, char *buf, size_t len)
{
	if (is_null(c, v) || (c->type == REPORT_STR && v->s[0] == '\0'))
		snprintf(buf, len, "-");
	else if (c->type == REPORT_STR)
		snprintf(buf, len, c->table, v->s);
	else if (c->type == REPORT_INT)
		snprintf(buf, len, c->table, v->i);
	else if (c->type == REPORT_BOOL)
		snprintf(buf, len, c->table, v->i ? "yes" : "no");
	else
		snprintf(buf, len, c->table, v->d);
}

/* A cell padded to its column's width (a note: as it is), control characters as '?'. */
static void table_cell(FILE *o, const struct report_col *c, const struct report_val *v)
{
	char buf[2048];
	int w = col_width(c);

	cell_text(c, v, buf, sizeof(buf));
	if (c->flags & REPORT_NOTE)
		w = 0;
	text_scrub(buf, strlen(buf));
	fprintf(o, w < 0 ? "%-*s" : "%*s", abs(w), buf);
}

static void json_value(FILE *o, const struct report_col *c, const struct report_val *v)
{
	if (v->null)
		fputs("null", o);
	else if (c->type == REPORT_STR)
		json_str_or_null(o, v->s);
	else if (c->type == REPORT_INT)
		fprintf(o, "%lld", v->i);
	else if (c->type == REPORT_BOOL)
		fputs(v->i ? "true" : "false", o);
	else if (c->csv && isfinite(v->d))	/* the digits the quantity has, as the CSV writes them */
		fprintf(o, c->csv, v->d);
	else
		json_num(o, v->d);
}

void report_members(FILE *out, const struct report_col *cols, size_t ncols,
		    const struct report_val *v)
{
	for (size_t i = 0; i < ncols; i++) {
		fputs(i ? ", " : "", out);
		json_str(out, cols[i].key);
		fputs(": ", out);
		json_value(out, &cols[i], &v[i]);
	}
}

void report_object(FILE *out, const struct report_col *cols, size_t ncols,
		   const struct report_val *v)
{
	fputc('{', out);
	report_members(out, cols, ncols, v);
	fputc('}', out);
}

static void header(struct report_rows *r)
{
	FILE *o = r->out;
	bool first = true;

	if (r->fmt == REPORT_CSV) {
		for (size_t i = 0; i < r->ncols; i++)
			fprintf(o, "%s%s", i ? "," : "", r->cols[i].key);
		fputc('\n', o);
		return;
	}
	fputs(r->indent, o);
	for (size_t i = 0; i < r->ncols; i++) {
		const struct report_col *c = &r->cols[i];

		if (!in_table(c))
			continue;
		fprintf(o, "%s%*s", first ? "" : "  ", col_width(c), c->head ? c->head : c->key);
		first = false;
	}
	fputc('\n', o);
}

void report_rows_begin(struct report_rows *r, FILE *out, enum report_fmt fmt,
		       const struct report_col *cols, size_t ncols)
{
	*r = (struct report_rows){ .out = out, .fmt = fmt, .cols = cols, .ncols = ncols, .indent = "" };
	if (fmt == REPORT_JSON)
		fputc('[', out);
	if (fmt == REPORT_CSV)
		header(r);	/* a CSV has its header even without rows */
}

void report_row(struct report_rows *r, const struct report_val *v)
{
	FILE *o = r->out;
	bool first = true;

	if (r->fmt == REPORT_JSON) {
		fputs(r->n++ ? ",\n " : "\n ", o);
		report_object(o, r->cols, r->ncols, v);
		return;
	}
	if (r->n++ == 0 && r->fmt == REPORT_TABLE)
		header(r);
	if (r->fmt == REPORT_CSV) {
		for (size_t i = 0; i < r->ncols; i++) {
			const struct report_col *c = &r->cols[i];

			fputs(i ? "," : "", o);
			if (is_null(c, &v[i]))
				continue;
			if (c->type == REPORT_STR)
				csv_str(o, v[i].s);
			else if (c->type == REPORT_INT)
				fprintf(o, "%lld", v[i].i);
			else if (c->type == REPORT_BOOL)
				fputs(v[i].i ? "true" : "false", o);
			else
				fprintf(o, c->csv ? c->csv : "%.10g", v[i].d);
		}
		fputc('\n', o);
		return;
	}
	fputs(r->indent, o);
	for (size_t i = 0; i < r->ncols; i++) {
		if (!in_table(&r->cols[i]))
			continue;
		fputs(first ? "" : "  ", o);
		table_cell(o, &r->cols[i], &v[i]);
		first = false;
	}
	for (size_t i = 0; i < r->ncols; i++)
		if ((r->cols[i].flags & REPORT_NOTE) && !is_null(&r->cols[i], &v[i]))
			table_cell(o, &r->cols[i], &v[i]);
	fputc('\n', o);
}

void report_rows_end(struct report_rows *r, const char *none)
{
	if (r->fmt == REPORT_JSON)
		fputs(r->n ? "\n]\n" : "]\n", r->out);
	else if (r->fmt == REPORT_TABLE && r->n == 0 && none)
		fprintf(r->out, "%s%s\n", r->indent, none);
}

/* ---- runs ------------------------------------------------------------ */

static const struct report_col run_cols[] = {
	{ "id", REPORT_INT, "%4lld", NULL, NULL, 0 },
	{ "wheel", REPORT_STR, "%-12s", NULL, NULL, 0 },
	{ "stand", REPORT_STR, "%-10s", NULL, NULL, 0 },
	{ "started_at", REPORT_STR, "%-20s", NULL, "started (UTC)", 0 },
	{ "stored_at", REPORT_STR, "%-20s", NULL, "stored (UTC)", 0 },
	{ "sample_rate", REPORT_NUM, "%9g", NULL, "rate [Hz]", 0 },
	{ "block", REPORT_INT, "%6lld", NULL, NULL, 0 },
	{ "window", REPORT_STR, "%-11s", NULL, NULL, 0 },
	{ "accepted", REPORT_INT, "%8lld", NULL, NULL, 0 },
	{ "rejected", REPORT_INT, "%8lld", NULL, NULL, 0 },
	{ "source", REPORT_STR, "%s", NULL, NULL, 0 },
	{ "source_sha256", REPORT_STR, "%s", NULL, NULL, REPORT_NO_TABLE },
	{ "frames", REPORT_INT, "%lld", NULL, NULL, REPORT_NO_TABLE },
	{ "exp_decay_per_s", REPORT_NUM, "%g", NULL, NULL, REPORT_NO_TABLE },
	{ "averages_target", REPORT_INT, "%lld", NULL, NULL, REPORT_NO_TABLE },
	{ "parent", REPORT_INT, "%lld", NULL, NULL, REPORT_NO_TABLE },
	{ "program_version", REPORT_STR, "%s", NULL, NULL, REPORT_NO_TABLE },
	{ "operator", REPORT_STR, "%s", NULL, NULL, REPORT_NO_TABLE },
	{ "notes", REPORT_STR, "%s", NULL, NULL, REPORT_NO_TABLE },
	{ "recording", REPORT_STR, "%s", NULL, NULL, REPORT_NO_TABLE },
	{ "uuid", REPORT_STR, "%s", NULL, NULL, REPORT_NO_TABLE },
};

static const char *or_null(const char *s)
{
	return s[0] ? s : NULL;
}

/* v [REPORT_N(run_cols)] from r; "parent" is null (NaN-less INT: -1 shown as null) when none */
static void run_vals(const struct store_run *r, struct report_val *v)
{
	struct report_val x[] = {
		REPORT_INTV(r->id), REPORT_STRV(r->wheel), REPORT_STRV(or_null(r->stand)), REPORT_STRV(r->started_at),
		REPORT_STRV(r->stored_at), REPORT_NUMV(r->sample_rate), REPORT_INTV(r->block), REPORT_STRV(r->window),
		REPORT_INTV(r->accepted), REPORT_INTV(r->rejected), REPORT_STRV(r->source),
		REPORT_STRV(or_null(r->source_sha256)), REPORT_INTV(r->frames),
		REPORT_NUMV(r->exp_decay), REPORT_INTV(r->averages_target),
		REPORT_NUMV(r->parent_id ? (double)r->parent_id : NAN),
		REPORT_STRV(r->program_version), REPORT_STRV(or_null(r->operator_)),
		REPORT_STRV(or_null(r->notes)), REPORT_STRV(or_null(r->recording)), REPORT_STRV(or_null(r->uuid)),
	};

	memcpy(v, x, sizeof(x));
}

static int run_row(void *arg, const struct store_run *r)
{
	struct report_val v[REPORT_N(run_cols)];

	run_vals(r, v);
	report_row(arg, v);
	return 0;
}

int report_runs(struct store *st, const struct store_filter *f, enum report_fmt fmt, FILE *out)
{
	struct report_rows r;
	int rc;

	report_rows_begin(&r, out, fmt, run_cols, REPORT_N(run_cols));
	rc = store_foreach_run(st, f, run_row, &r);
	report_rows_end(&r, "no runs");
	return rc;
}

/* ---- peaks ----------------------------------------------------------- */

static const struct report_col peak_cols[] = {
	{ "channel", REPORT_STR, "%-10s", NULL, NULL, 0 },
	{ "kind", REPORT_STR, "%-13s", NULL, NULL, 0 },
	{ "frequency_hz", REPORT_NUM, "%14.2f", "%.4f", "frequency [Hz]", 0 },
	{ "level_db", REPORT_NUM, "%10.2f", "%.3f", "level [dB]", 0 },
	{ "damping_ratio", REPORT_NUM, "%10.5f", "%.7g", "damping", 0 },
	{ "coherence", REPORT_NUM, "%9.3f", "%.4f", NULL, 0 },
	{ "prominence_db", REPORT_NUM, "%15.2f", "%.2f", "prominence [dB]", 0 },
};

static int peak_row(void *arg, const struct store_peak *p)
{
	struct report_val v[] = {
		REPORT_STRV(p->channel), REPORT_STRV(p->antiresonance ? "antiresonance" : "peak"),
		REPORT_NUMV(p->frequency_hz), REPORT_NUMV(p->level_db), REPORT_NUMV(p->damping_ratio),
		REPORT_NUMV(p->coherence), REPORT_NUMV(p->prominence_db),
	};

	report_row(arg, v);
	return 0;
}

int report_peaks(struct store *st, int64_t run, enum report_fmt fmt, FILE *out)
{
	struct report_rows r;
	struct store_run sr;
	int rc;

	if ((rc = store_get_run(st, run, &sr)) < 0)
		return rc;
	report_rows_begin(&r, out, fmt, peak_cols, REPORT_N(peak_cols));
	rc = store_foreach_peak(st, run, NULL, peak_row, &r);
	report_rows_end(&r, "no peaks");
	return rc;
}

/* ---- spectrum -------------------------------------------------------- */

/* The lines of a complex quantity (an FRF); a spectrum's are the first two. */
static const struct report_col line_cols[] = {
	{ "frequency_hz", REPORT_NUM, "%14.4f", "%.4f", "frequency [Hz]", 0 },
	{ "magnitude", REPORT_NUM, "%16.9g", "%.9g", NULL, 0 },
	{ "phase_deg", REPORT_NUM, "%12.6f", "%.6f", "phase [deg]", 0 },
	{ "coherence", REPORT_NUM, "%9.6f", "%.6f", NULL, 0 },
};

static int line_row(void *arg, double f, double mag, double ph, double coh)
{
	struct report_val v[] = { REPORT_NUMV(f), REPORT_NUMV(mag), REPORT_NUMV(ph), REPORT_NUMV(coh) };

	report_row(arg, v);
	return 0;
}

int report_spectrum(struct store *st, int64_t run, const char *channel, const char *quantity,
		    double flo, double fhi, enum report_fmt fmt, FILE *out)
{
	struct store_channel ch[CFG_MAX_CHANNELS];
	const struct quantity *q;
	struct report_rows r;
	struct store_run sr;
	int rc, n, found = -1;

	if ((rc = store_get_run(st, run, &sr)) < 0)
		return rc;
	if ((n = store_get_channels(st, run, ch, CFG_MAX_CHANNELS)) < 0)
		return n;
	for (int i = 0; i < n; i++)
		if (strcmp(ch[i].name, channel) == 0)
			found = i;
	if (found < 0) {
		log_err("run %lld has no channel '%s'", (long long)run, channel);
		return -ENOENT;
	}
	if (quantity == NULL)
		quantity = report_default_quantity(st, run, &ch[found]);
	if ((rc = store_has_spectrum(st, run, channel, quantity)) <= 0) {
		if (rc == 0)
			log_err("run %lld has no %s spectrum for channel '%s'", (long long)run, quantity,
				channel);
		return rc < 0 ? rc : -ENOENT;
	}
	q = quantity_find(quantity);
	report_rows_begin(&r, out, fmt, line_cols, q && q->is_complex ? 4 : 2);
	rc = store_foreach_line(st, run, channel, quantity, flo, fhi, line_row, &r);
	report_rows_end(&r, "no lines in the band");
	return rc;
}

const char *report_default_quantity(struct store *st, int64_t run, const struct store_channel *ch)
{
	const char *h1 = quantity_get(QUANTITY_ACCELERANCE_H1)->name;

	if (ch->force)
		return quantity_get(QUANTITY_FORCE)->name;
	return store_has_spectrum(st, run, ch->name, h1) == 1 ? h1
	       : quantity_get(QUANTITY_ACCELERATION)->name;
}

/* ---- show: the complete provenance of a run ---------------------------- */

static const struct report_col channel_cols[] = {
	{ "position", REPORT_INT, "%3lld", NULL, "pos", 0 },
	{ "name", REPORT_STR, "%-10s", NULL, "channel", 0 },
	{ "file_index", REPORT_INT, "%6lld", NULL, "column", 0 },
	{ "kind", REPORT_STR, "%-12s", NULL, NULL, 0 },
	{ "unit", REPORT_STR, "%-5s", NULL, NULL, 0 },
	{ "sensitivity", REPORT_NUM, "%11.4g", NULL, NULL, 0 },
	{ "sensitivity_unit", REPORT_STR, "%-4s", NULL, "(per)", 0 },
	{ "noise_floor", REPORT_NUM, "%18.3g", NULL, "noise floor [/Hz]", 0 },
};

static void channel_rows(const struct store_channel *ch, int n, enum report_fmt fmt, FILE *out)
{
	struct report_rows r;

	report_rows_begin(&r, out, fmt, channel_cols, REPORT_N(channel_cols));
	for (int i = 0; i < n; i++) {
		struct report_val v[] = {
			REPORT_INTV(ch[i].position), REPORT_STRV(ch[i].name),
			REPORT_INTV(ch[i].file_index),
			REPORT_STRV(ch[i].force ? "force" : "acceleration"),
			REPORT_STRV(ch[i].force ? "N" : "m/s^2"), REPORT_NUMV(ch[i].sensitivity),
			REPORT_STRV(ch[i].force ? "mV/N" : "mV/g"), REPORT_NUMV(ch[i].noise_floor),
		};

		report_row(&r, v);
	}
	if (fmt == REPORT_JSON)
		fputc(']', out);	/* inside the run's object: no line break */
	else
		report_rows_end(&r, "no channels");
}

static int show_json(struct store *st, const struct store_run *r, const struct store_channel *ch,
		     int n, const char *cfgtext, FILE *out)
{
	struct report_val v[REPORT_N(run_cols)];
	int rc;

	run_vals(r, v);
	fputs("{\"run\": ", out);
	report_object(out, run_cols, REPORT_N(run_cols), v);
	fputs(",\n\"force_window_s\": ", out);
	json_num(out, r->force_window);
	fputs(",\n\"channels\": ", out);
	channel_rows(ch, n, REPORT_JSON, out);
	fputs(",\n\"impacts\": ", out);
	if ((rc = report_impacts(st, r->id, REPORT_JSON, out)) < 0)
		return rc;
	fputs(",\n\"edits\": ", out);
	if ((rc = report_edits(st, r->id, REPORT_JSON, NULL, out)) < 0)
		return rc;
	fputs(",\n\"config\": ", out);
	json_str(out, cfgtext);
	fputs("}\n", out);
	return 0;
}

/* "  label      value\n", the value as a table shows text */
static void field(FILE *out, const char *label, const char *value)
{
	fprintf(out, "  %-10s ", label);
	report_text(out, "%s\n", value);
}

static int count_edit(void *arg, const struct store_edit *e)
{
	(void)e;
	++*(int *)arg;
	return 0;
}

static int show_table(struct store *st, const struct store_run *r, const struct store_channel *ch,
		      int n, const char *cfgtext, FILE *out)
{
	char line[160];
	int rc, nedits = 0;

	fprintf(out, "run %lld\n", (long long)r->id);
	field(out, "wheel", r->wheel[0] ? r->wheel : "-");
	field(out, "started", r->started_at);	/* the measurement */
	field(out, "stored", r->stored_at);
	field(out, "source", r->source);
	field(out, "sha256", r->source_sha256[0] ? r->source_sha256 : "-");
	field(out, "program", r->program_version);
	if (r->operator_[0])
		field(out, "operator", r->operator_);
	if (r->notes[0])
		field(out, "notes", r->notes);
	if (r->parent_id)
		fprintf(out, "  %-10s run %lld\n", "parent", (long long)r->parent_id);
	if (r->recording[0])
		field(out, "recording", r->recording);
	if ((rc = store_foreach_edit(st, r->id, count_edit, &nedits)) < 0)
		return rc;
	if (nedits) {		/* what was changed after it was stored, the old values kept */
		fputs("  changed:\n", out);
		if ((rc = report_edits(st, r->id, REPORT_TABLE, "    ", out)) < 0)
			return rc;
	}
	if ((rc = store_get_gap_count(st, r->id)) < 0)
		return rc;
	if (rc > 0)
		fprintf(out, "  gaps       %d in the stream (table gaps); a hit across one is data_gap\n", rc);
	fprintf(out, "  sampling   %g Hz, %lld frames (%.3f s); records of %lld frames, df %.4g Hz\n",
		r->sample_rate, (long long)r->frames, (double)r->frames / r->sample_rate,
		(long long)r->block, r->sample_rate / (double)r->block);
	if (strcmp(r->window, "exponential") == 0)
		snprintf(line, sizeof(line), "exponential, decay %.4g 1/s (removed from the damping "
			 "ratios)", r->exp_decay);
	else
		snprintf(line, sizeof(line), "%s", r->window);
	field(out, "window", line);
	if (r->force_window > 0)
		fprintf(out, "  force      force window %.4g s after the trigger\n", r->force_window);
	if (r->averages_target)
		snprintf(line, sizeof(line), "target: %lld averages", (long long)r->averages_target);
	fprintf(out, "  hits       %lld accepted, %lld rejected (%s)\n\n", (long long)r->accepted,
		(long long)r->rejected, r->averages_target ? line : "target: every accepted hit");
	channel_rows(ch, n, REPORT_TABLE, out);
	fputc('\n', out);
	if ((rc = report_impacts(st, r->id, REPORT_TABLE, out)) < 0)
		return rc;
	fputs("\nconfiguration:\n", out);
	for (const char *p = cfgtext; *p;) {
		const char *e = strchr(p, '\n');
		int len = e ? (int)(e - p) : (int)strlen(p);

		fprintf(out, "  %.*s\n", len, p);
		p += len + (e != NULL);
	}
	return 0;
}

int report_show(struct store *st, int64_t run, enum report_fmt fmt, FILE *out)
{
	static char cfgtext[16384];
	struct store_channel ch[CFG_MAX_CHANNELS];
	struct store_run r;
	int rc, n;

	if ((rc = store_get_run(st, run, &r)) < 0)
		return rc;
	if ((n = store_get_channels(st, run, ch, CFG_MAX_CHANNELS)) < 0)
		return n;
	if ((rc = store_get_config(st, run, cfgtext, sizeof(cfgtext))) < 0)
		return rc;
	return fmt == REPORT_JSON ? show_json(st, &r, ch, n, cfgtext, out)
				  : show_table(st, &r, ch, n, cfgtext, out);
}

/* ---- summary --------------------------------------------------------- */

int report_summary(struct store *st, int64_t run, enum report_fmt fmt, FILE *out)
{
	struct store_run r;
	int rc;

	if ((rc = store_get_run(st, run, &r)) < 0)
		return rc;
	if (fmt == REPORT_JSON) {
		struct report_val v[REPORT_N(run_cols)];

		run_vals(&r, v);
		fputs("{\"run\": ", out);
		report_object(out, run_cols, REPORT_N(run_cols), v);
		fputs(",\n\"impacts\": ", out);
		if ((rc = report_impacts(st, run, REPORT_JSON, out)) < 0)
			return rc;
		fputs(",\n\"peaks\": ", out);
		if ((rc = report_peaks(st, run, REPORT_JSON, out)) < 0)
			return rc;
		fputs("}\n", out);
		return 0;
	}
	fprintf(out, "run %lld  wheel ", (long long)r.id);
	report_text(out, "%s", r.wheel[0] ? r.wheel : "-");
	report_text(out, "  source %s\n", r.source);
	fprintf(out, "  %g Hz, block %lld (df %.4g Hz), window %s (decay %.4g 1/s), %lld frames\n",
		r.sample_rate, (long long)r.block, r.sample_rate / (double)r.block, r.window,
		r.exp_decay, (long long)r.frames);
	fprintf(out, "  hits: %lld accepted, %lld rejected\n\n", (long long)r.accepted,
		(long long)r.rejected);
	if ((rc = report_impacts(st, run, REPORT_TABLE, out)) < 0)
		return rc;
	fputc('\n', out);
	return report_peaks(st, run, REPORT_TABLE, out);
}

/*
 * report.c - stored runs as tables, JSON or CSV (see report.h).
 */
#include "report.h"
#include "json.h"
#include "log.h"
#include "store.h"

#include <errno.h>
#include <math.h>
#include <string.h>

struct ctx {
	FILE *out;
	enum report_fmt fmt;
	int n;			/* rows written */
};

/* A JSON list opens with '['; a table with no rows says so. */
static void list_begin(const struct ctx *c)
{
	if (c->fmt == REPORT_JSON)
		fputc('[', c->out);
}

static void list_end(const struct ctx *c, const char *none)
{
	if (c->fmt == REPORT_JSON)
		fputs(c->n ? "\n]\n" : "]\n", c->out);
	else if (c->fmt == REPORT_TABLE && c->n == 0)
		fprintf(c->out, "%s\n", none);
}

/* ---- runs ------------------------------------------------------------ */

static int run_row(void *arg, const struct store_run *r)
{
	struct ctx *c = arg;
	FILE *o = c->out;

	if (c->fmt == REPORT_JSON) {
		fputs(c->n ? ",\n " : "\n ", o);
		fprintf(o, "{\"id\": %lld, \"wheel\": ", (long long)r->id);
		json_str(o, r->wheel);
		fputs(", \"started_at\": ", o);
		json_str(o, r->started_at);
		fputs(", \"source\": ", o);
		json_str(o, r->source);
		fputs(", \"source_sha256\": ", o);
		json_str_or_null(o, r->source_sha256[0] ? r->source_sha256 : NULL);
		fputs(", \"sample_rate\": ", o);
		json_num(o, r->sample_rate);
		fprintf(o, ", \"block\": %lld, \"frames\": %lld, \"window\": ", (long long)r->block,
			(long long)r->frames);
		json_str(o, r->window);
		fputs(", \"exp_decay_per_s\": ", o);
		json_num(o, r->exp_decay);
		fprintf(o, ", \"averages_target\": %lld, \"accepted\": %lld, \"rejected\": %lld, "
			"\"parent\": ", (long long)r->averages_target, (long long)r->accepted,
			(long long)r->rejected);
		if (r->parent_id)
			fprintf(o, "%lld", (long long)r->parent_id);
		else
			fputs("null", o);
		fputs(", \"program_version\": ", o);
		json_str(o, r->program_version);
		fputs(", \"operator\": ", o);
		json_str_or_null(o, r->operator_[0] ? r->operator_ : NULL);
		fputs(", \"notes\": ", o);
		json_str_or_null(o, r->notes[0] ? r->notes : NULL);
		fputs(", \"recording\": ", o);
		json_str_or_null(o, r->recording[0] ? r->recording : NULL);
		fputc('}', o);
	} else if (c->fmt == REPORT_CSV) {
		if (c->n == 0)
			fputs("id,wheel,started_at,source,sample_rate,block,window,accepted,rejected\n", o);
		fprintf(o, "%lld,\"%s\",%s,\"%s\",%g,%lld,%s,%lld,%lld\n", (long long)r->id, r->wheel,
			r->started_at, r->source, r->sample_rate, (long long)r->block, r->window,
			(long long)r->accepted, (long long)r->rejected);
	} else {
		if (c->n == 0)
			fprintf(o, "%4s  %-12s  %-20s  %9s  %6s  %-11s  %8s  %8s  %s\n", "id", "wheel",
				"started (UTC)", "rate [Hz]", "block", "window", "accepted", "rejected",
				"source");
		fprintf(o, "%4lld  %-12s  %-20s  %9g  %6lld  %-11s  %8lld  %8lld  %s\n",
			(long long)r->id, r->wheel[0] ? r->wheel : "-", r->started_at, r->sample_rate,
			(long long)r->block, r->window, (long long)r->accepted, (long long)r->rejected,
			r->source);
	}
	c->n++;
	return 0;
}

int report_runs(struct store *st, const struct store_filter *f, enum report_fmt fmt, FILE *out)
{
	struct ctx c = { out, fmt, 0 };
	int rc;

	list_begin(&c);
	rc = store_foreach_run(st, f, run_row, &c);
	list_end(&c, "no runs");
	return rc;
}

static int need_run(struct store *st, int64_t run, struct store_run *r)
{
	int rc = store_get_run(st, run, r);

	if (rc == -ENOENT)
		log_err("no run %lld in the database", (long long)run);
	return rc;
}

/* ---- impacts --------------------------------------------------------- */

static int hit_row(void *arg, const struct store_hit *h)
{
	struct ctx *c = arg;
	FILE *o = c->out;

	if (c->fmt == REPORT_JSON) {
		fputs(c->n ? ",\n " : "\n ", o);
		fprintf(o, "{\"index\": %d, \"sample_index\": %lld, \"time_s\": ", h->index,
			(long long)h->sample_index);
		json_num(o, h->time_s);
		fprintf(o, ", \"status\": \"%s\", \"reason\": ", h->accepted ? "accepted" : "rejected");
		json_str_or_null(o, h->reason);
		fputs(", \"double_hit_ratio\": ", o);
		json_num(o, h->double_hit_ratio);
		fputs(", \"overrode\": ", o);
		json_str_or_null(o, h->overrode);
		fputc('}', o);
	} else if (c->fmt == REPORT_CSV) {
		if (c->n == 0)
			fputs("index,sample_index,time_s,status,reason,double_hit_ratio,overrode\n", o);
		fprintf(o, "%d,%lld,%.6f,%s,%s,", h->index, (long long)h->sample_index, h->time_s,
			h->accepted ? "accepted" : "rejected", h->reason ? h->reason : "");
		if (isfinite(h->double_hit_ratio))
			fprintf(o, "%.4f", h->double_hit_ratio);
		fprintf(o, ",%s\n", h->overrode ? h->overrode : "");
	} else {
		if (c->n == 0)
			fprintf(o, "%5s  %10s  %10s  %-8s  %-10s  %s\n", "hit", "frame", "time [s]",
				"status", "reason", "2nd-hit ratio");
		fprintf(o, "%5d  %10lld  %10.4f  %-8s  %-10s  ", h->index, (long long)h->sample_index,
			h->time_s, h->accepted ? "accepted" : "rejected", h->reason ? h->reason : "-");
		if (isfinite(h->double_hit_ratio))
			fprintf(o, "%.3f", h->double_hit_ratio);
		else
			fputs("-", o);
		if (h->overrode)
			fprintf(o, "  (the operator's; automatic: %s)", h->overrode);
		fputc('\n', o);
	}
	c->n++;
	return 0;
}

int report_impacts(struct store *st, int64_t run, enum report_fmt fmt, FILE *out)
{
	struct ctx c = { out, fmt, 0 };
	struct store_run r;
	int rc;

	if ((rc = need_run(st, run, &r)) < 0)
		return rc;
	list_begin(&c);
	rc = store_foreach_hit(st, run, hit_row, &c);
	list_end(&c, "no hits");
	return rc;
}

/* ---- peaks ----------------------------------------------------------- */

static int peak_row(void *arg, const struct store_peak *p)
{
	struct ctx *c = arg;
	FILE *o = c->out;
	const char *kind = p->antiresonance ? "antiresonance" : "peak";

	if (c->fmt == REPORT_JSON) {
		fputs(c->n ? ",\n " : "\n ", o);
		fputs("{\"channel\": ", o);
		json_str(o, p->channel);
		fprintf(o, ", \"kind\": \"%s\", \"frequency_hz\": ", kind);
		json_num(o, p->frequency_hz);
		fputs(", \"level_db\": ", o);
		json_num(o, p->level_db);
		fputs(", \"damping_ratio\": ", o);
		json_num(o, p->damping_ratio);
		fputs(", \"coherence\": ", o);
		json_num(o, p->coherence);
		fputs(", \"prominence_db\": ", o);
		json_num(o, p->prominence_db);
		fputc('}', o);
	} else if (c->fmt == REPORT_CSV) {
		if (c->n == 0)
			fputs("channel,kind,frequency_hz,level_db,damping_ratio,coherence\n", o);
		fprintf(o, "%s,%s,%.4f,%.3f,", p->channel, kind, p->frequency_hz, p->level_db);
		if (isfinite(p->damping_ratio))
			fprintf(o, "%.6f", p->damping_ratio);
		fputc(',', o);
		if (isfinite(p->coherence))
			fprintf(o, "%.4f", p->coherence);
		fputc('\n', o);
	} else {
		if (c->n == 0)
			fprintf(o, "%-10s  %-13s  %14s  %10s  %10s  %9s\n", "channel", "kind",
				"frequency [Hz]", "level [dB]", "damping", "coherence");
		fprintf(o, "%-10s  %-13s  %14.2f  %10.2f  ", p->channel, kind, p->frequency_hz,
			p->level_db);
		if (isfinite(p->damping_ratio))
			fprintf(o, "%10.5f  ", p->damping_ratio);
		else
			fprintf(o, "%10s  ", "-");
		if (isfinite(p->coherence))
			fprintf(o, "%9.3f\n", p->coherence);
		else
			fprintf(o, "%9s\n", "-");
	}
	c->n++;
	return 0;
}

int report_peaks(struct store *st, int64_t run, enum report_fmt fmt, FILE *out)
{
	struct ctx c = { out, fmt, 0 };
	struct store_run r;
	int rc;

	if ((rc = need_run(st, run, &r)) < 0)
		return rc;
	list_begin(&c);
	rc = store_foreach_peak(st, run, NULL, peak_row, &c);
	list_end(&c, "no peaks");
	return rc;
}

/* ---- spectrum -------------------------------------------------------- */

struct line_ctx {
	struct ctx c;
	int with_phase;
};

static int line_row(void *arg, double f, double mag, double ph, double coh)
{
	struct line_ctx *l = arg;
	FILE *o = l->c.out;

	if (l->c.fmt == REPORT_JSON) {
		fputs(l->c.n ? ",\n " : "\n ", o);
		fputs("{\"frequency_hz\": ", o);
		json_num(o, f);
		fputs(", \"magnitude\": ", o);
		fprintf(o, "%.9g", mag);
		if (l->with_phase) {
			fputs(", \"phase_deg\": ", o);
			json_num(o, ph);
			fputs(", \"coherence\": ", o);
			json_num(o, coh);
		}
		fputc('}', o);
	} else {
		fprintf(o, "%.6f,%.9g", f, mag);
		if (l->with_phase) {
			fputc(',', o);
			if (isfinite(ph))
				fprintf(o, "%.6f", ph);
			fputc(',', o);
			if (isfinite(coh))
				fprintf(o, "%.6f", coh);
		}
		fputc('\n', o);
	}
	l->c.n++;
	return 0;
}

int report_spectrum(struct store *st, int64_t run, const char *channel, const char *quantity,
		    double flo, double fhi, enum report_fmt fmt, FILE *out)
{
	struct line_ctx l = { { out, fmt, 0 }, 0 };
	struct store_channel ch[32];
	struct store_run r;
	int rc, n, found = -1;

	if ((rc = need_run(st, run, &r)) < 0)
		return rc;
	if ((n = store_get_channels(st, run, ch, 32)) < 0)
		return n;
	for (int i = 0; i < n; i++)
		if (strcmp(ch[i].name, channel) == 0)
			found = i;
	if (found < 0) {
		log_err("run %lld has no channel '%s'", (long long)run, channel);
		return -ENOENT;
	}
	if (quantity == NULL) {
		if (ch[found].force)
			quantity = "force_spectrum";
		else
			quantity = store_has_spectrum(st, run, channel, "accelerance_h1") == 1
					   ? "accelerance_h1" : "acceleration_spectrum";
	}
	if ((rc = store_has_spectrum(st, run, channel, quantity)) <= 0) {
		if (rc == 0)
			log_err("run %lld has no %s spectrum for channel '%s'", (long long)run, quantity,
				channel);
		return rc < 0 ? rc : -ENOENT;
	}
	l.with_phase = strcmp(quantity, "acceleration_spectrum") != 0 &&
		       strcmp(quantity, "force_spectrum") != 0;
	if (fmt == REPORT_JSON)
		fputc('[', out);
	else
		fputs(l.with_phase ? "frequency_hz,magnitude,phase_deg,coherence\n"
				   : "frequency_hz,magnitude\n", out);
	rc = store_foreach_line(st, run, channel, quantity, flo, fhi, line_row, &l);
	if (fmt == REPORT_JSON)
		fputs(l.c.n ? "\n]\n" : "]\n", out);
	return rc;
}

/* ---- show: the complete provenance of a run ---------------------------- */

int report_show(struct store *st, int64_t run, enum report_fmt fmt, FILE *out)
{
	static char cfgtext[16384];
	struct store_channel ch[32];
	struct store_run r;
	int rc, n;

	if ((rc = need_run(st, run, &r)) < 0)
		return rc;
	if ((n = store_get_channels(st, run, ch, 32)) < 0)
		return n;
	if ((rc = store_get_config(st, run, cfgtext, sizeof(cfgtext))) < 0)
		return rc;
	if (fmt == REPORT_JSON) {
		struct ctx c = { out, REPORT_JSON, 0 };

		fputs("{\"run\": ", out);
		run_row(&c, &r);
		fputs(",\n\"force_window_s\": ", out);
		json_num(out, r.force_window);
		fputs(",\n\"channels\": [", out);
		for (int i = 0; i < n; i++) {
			fprintf(out, "%s{\"position\": %d, \"name\": ", i ? ", " : "", ch[i].position);
			json_str(out, ch[i].name);
			fprintf(out, ", \"file_index\": %d, \"kind\": \"%s\", \"unit\": \"%s\", "
				     "\"sensitivity\": %.10g, \"sensitivity_unit\": \"%s\", \"noise_floor\": ",
				ch[i].file_index, ch[i].force ? "force" : "acceleration",
				ch[i].force ? "N" : "m/s^2", ch[i].sensitivity, ch[i].force ? "mV/N" : "mV/g");
			json_num(out, ch[i].noise_floor);
			fputc('}', out);
		}
		fputs("],\n\"impacts\": ", out);
		if ((rc = report_impacts(st, run, REPORT_JSON, out)) < 0)
			return rc;
		fputs(",\n\"config\": ", out);
		json_str(out, cfgtext);
		fputs("}\n", out);
		return 0;
	}
	fprintf(out, "run %lld\n", (long long)r.id);
	fprintf(out, "  wheel      %s\n", r.wheel[0] ? r.wheel : "-");
	fprintf(out, "  started    %s\n", r.started_at);
	fprintf(out, "  source     %s\n", r.source);
	fprintf(out, "  sha256     %s\n", r.source_sha256[0] ? r.source_sha256 : "-");
	fprintf(out, "  program    %s\n", r.program_version);
	if (r.operator_[0])
		fprintf(out, "  operator   %s\n", r.operator_);
	if (r.notes[0])
		fprintf(out, "  notes      %s\n", r.notes);
	if (r.parent_id)
		fprintf(out, "  parent     run %lld\n", (long long)r.parent_id);
	if (r.recording[0])
		fprintf(out, "  recording  %s\n", r.recording);
	if ((rc = store_get_gap_count(st, run)) < 0)
		return rc;
	if (rc > 0)
		fprintf(out, "  gaps       %d in the stream (table gaps); a hit across one is data_gap\n", rc);
	fprintf(out, "  sampling   %g Hz, %lld frames (%.3f s); records of %lld frames, df %.4g Hz\n",
		r.sample_rate, (long long)r.frames, (double)r.frames / r.sample_rate,
		(long long)r.block, r.sample_rate / (double)r.block);
	if (strcmp(r.window, "exponential") == 0)
		fprintf(out, "  window     exponential, decay %.4g 1/s (removed from the damping ratios)\n",
			r.exp_decay);
	else
		fprintf(out, "  window     %s\n", r.window);
	if (r.force_window > 0)
		fprintf(out, "  force      force window %.4g s after the trigger\n", r.force_window);
	if (r.averages_target)
		fprintf(out, "  hits       %lld accepted, %lld rejected (target: %lld averages)\n",
			(long long)r.accepted, (long long)r.rejected, (long long)r.averages_target);
	else
		fprintf(out, "  hits       %lld accepted, %lld rejected (target: every accepted hit)\n",
			(long long)r.accepted, (long long)r.rejected);
	fprintf(out, "\n%3s  %-10s  %6s  %-12s  %14s  %22s\n", "pos", "channel", "column", "kind",
		"sensitivity", "noise floor");
	for (int i = 0; i < n; i++) {
		fprintf(out, "%3d  %-10s  %6d  %-12s  %9.4g %-4s  ", ch[i].position, ch[i].name,
			ch[i].file_index, ch[i].force ? "force" : "acceleration", ch[i].sensitivity,
			ch[i].force ? "mV/N" : "mV/g");
		if (isfinite(ch[i].noise_floor))
			fprintf(out, "%11.3g %s/Hz\n", ch[i].noise_floor, ch[i].force ? "N" : "(m/s^2)");
		else
			fprintf(out, "%22s\n", "-");
	}
	fputc('\n', out);
	if ((rc = report_impacts(st, run, REPORT_TABLE, out)) < 0)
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

/* ---- summary --------------------------------------------------------- */

int report_summary(struct store *st, int64_t run, enum report_fmt fmt, FILE *out)
{
	struct store_run r;
	int rc;

	if ((rc = need_run(st, run, &r)) < 0)
		return rc;
	if (fmt == REPORT_JSON) {
		struct ctx c = { out, REPORT_JSON, 0 };

		fputs("{\"run\": ", out);
		run_row(&c, &r);
		fputs(",\n\"impacts\": ", out);
		if ((rc = report_impacts(st, run, REPORT_JSON, out)) < 0)
			return rc;
		fputs(",\n\"peaks\": ", out);
		if ((rc = report_peaks(st, run, REPORT_JSON, out)) < 0)
			return rc;
		fputs("}\n", out);
		return 0;
	}
	fprintf(out, "run %lld  wheel %s  source %s\n", (long long)r.id, r.wheel[0] ? r.wheel : "-",
		r.source);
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

/*
 * check.c - a run against a reference (see check.h).
 */
#include "check.h"
#include "json.h"
#include "log.h"
#include "match.h"
#include "outfile.h"
#include "store.h"

#include <errno.h>
#include <math.h>
#include <stdbool.h>
#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* A set of modes: (channel, frequency, damping). */
struct modeset {
	size_t n;
	char channel[CHECK_MAX][32];
	double f[CHECK_MAX], zeta[CHECK_MAX];
};

static int add(struct modeset *s, const char *channel, double f, double zeta)
{
	if (s->n == CHECK_MAX) {
		log_err("more than %d modes to check", CHECK_MAX);
		return -E2BIG;
	}
	snprintf(s->channel[s->n], sizeof(s->channel[0]), "%s", channel ? channel : "");
	s->f[s->n] = f;
	s->zeta[s->n++] = zeta;
	return 0;
}

static int take_peak(void *arg, const struct store_peak *p)
{
	return p->antiresonance ? 0 : add(arg, p->channel, p->frequency_hz, p->damping_ratio);
}

static int take_mode(void *arg, const struct store_fit_mode *m)
{
	return add(arg, NULL, m->frequency_hz, m->damping_ratio);
}

/* What a golden file holds: "peaks" (with channels) or "modes", into s. 0 or -EINVAL (logged). */
static int load_golden(const char *path, struct modeset *s, const char **what)
{
	static const char sql[] =
		"SELECT json_extract(value, '$.channel'), json_extract(value, '$.kind'),"
		" json_extract(value, '$.frequency_hz'), json_extract(value, '$.damping_ratio'),"
		" json_type(value, '$.frequency_hz'), key FROM json_each(?1)";
	FILE *f = fopen(path, "r");
	char *text = NULL;
	size_t len = 0;
	sqlite3 *db = NULL;
	sqlite3_stmt *q = NULL;
	int rc = -EINVAL, step, peaks = -1;

	if (f == NULL || getdelim(&text, &len, '\0', f) < 0) {
		log_err("%s: %s", path, f ? "cannot be read" : strerror(errno));
		goto out;
	}
	if (sqlite3_open(":memory:", &db) != SQLITE_OK ||
	    sqlite3_prepare_v2(db, sql, -1, &q, NULL) != SQLITE_OK) {
		log_err("%s: cannot read JSON (SQLite: %s)", path, db ? sqlite3_errmsg(db) : "no memory");
		goto out;
	}
	sqlite3_bind_text(q, 1, text, -1, SQLITE_STATIC);
	while ((step = sqlite3_step(q)) == SQLITE_ROW) {
		const char *ch = (const char *)sqlite3_column_text(q, 0);
		const char *kind = (const char *)sqlite3_column_text(q, 1);
		const char *ftype = (const char *)sqlite3_column_text(q, 4);

		if (ftype == NULL || (strcmp(ftype, "real") != 0 && strcmp(ftype, "integer") != 0)) {
			log_err("%s: item %d has no frequency_hz number: not a run's peaks or modes "
				"(impactctl peaks|modes RUN --json)", path, sqlite3_column_int(q, 5));
			goto out;
		}
		if (peaks < 0)
			peaks = ch != NULL;
		if (peaks != (ch != NULL)) {
			log_err("%s: item %d: peaks (with a channel) and modes mixed", path,
				sqlite3_column_int(q, 5));
			goto out;
		}
		if (kind && strcmp(kind, "peak") != 0)
			continue;	/* antiresonances are not modes */
		if (add(s, ch, sqlite3_column_double(q, 2), sqlite3_column_type(q, 3) == SQLITE_NULL
			? NAN : sqlite3_column_double(q, 3)) < 0)
			goto out;
	}
	if (step != SQLITE_DONE) {
		log_err("%s: not JSON, or not a list of objects: %s", path, sqlite3_errmsg(db));
		goto out;
	}
	if (s->n == 0) {
		log_err("%s: no peak or mode to check against", path);
		goto out;
	}
	*what = peaks ? "peaks" : "modes";
	rc = 0;
out:
	sqlite3_finalize(q);
	sqlite3_close(db);
	free(text);
	if (f)
		fclose(f);
	return rc;
}

/* Judge one reference item against the run's partner set in it (NaN: none). */
static void judge(struct check_item *it, const struct check_limits *l)
{
	double shift = 100 * (it->f - it->f_ref) / it->f_ref;
	double dz = 100 * (it->zeta - it->zeta_ref) / it->zeta_ref;
	const char *at = it->channel[0] ? it->channel : "mode";

	if (isnan(it->f))
		snprintf(it->why, sizeof(it->why), "%s %.2f Hz: no mode within %.3g %% in the run", at,
			 it->f_ref, 100 * l->tol);
	else if (!isnan(l->max_shift) && fabs(shift) > l->max_shift)
		snprintf(it->why, sizeof(it->why), "%s %.2f Hz: moved to %.2f Hz, %+.3f %% (more than "
			 "%.3g %%)", at, it->f_ref, it->f, shift, l->max_shift);
	else if (!isnan(l->max_damping) && !isnan(dz) && fabs(dz) > l->max_damping)
		snprintf(it->why, sizeof(it->why), "%s %.2f Hz: damping %.5f -> %.5f, %+.1f %% (more "
			 "than %.3g %%)", at, it->f_ref, it->zeta_ref, it->zeta, dz, l->max_damping);
	it->failed = it->why[0] != '\0';
}

/* Pair ref with run channel by channel (or all at once: no channel) and judge each. */
static int compare(const struct modeset *ref, const struct modeset *run, const struct check_limits *l,
		   struct check_result *res)
{
	static double fr[CHECK_MAX], fm[CHECK_MAX];
	static int ir[CHECK_MAX], im[CHECK_MAX], mr[CHECK_MAX], mm[CHECK_MAX];
	bool done[CHECK_MAX] = { false };
	int rc;

	res->n = res->failed = 0;
	for (size_t i = 0; i < ref->n; i++) {
		size_t nr = 0, nm = 0;

		if (done[i])
			continue;
		for (size_t k = i; k < ref->n; k++)	/* this channel's reference modes */
			if (strcmp(ref->channel[k], ref->channel[i]) == 0) {
				ir[nr] = (int)k;
				fr[nr++] = ref->f[k];
				done[k] = true;
			}
		for (size_t k = 0; k < run->n; k++)
			if (strcmp(run->channel[k], ref->channel[i]) == 0) {
				im[nm] = (int)k;
				fm[nm++] = run->f[k];
			}
		if ((rc = match_nearest(fr, nr, fm, nm, l->tol, mr, mm)) < 0)
			return rc;
		for (size_t k = 0; k < nr; k++) {
			struct check_item *it = &res->item[res->n++];
			int p = mr[k] >= 0 ? im[mr[k]] : -1;

			memset(it, 0, sizeof(*it));
			snprintf(it->channel, sizeof(it->channel), "%s", ref->channel[ir[k]]);
			it->f_ref = ref->f[ir[k]];
			it->zeta_ref = ref->zeta[ir[k]];
			it->f = p >= 0 ? run->f[p] : NAN;
			it->zeta = p >= 0 ? run->zeta[p] : NAN;
			judge(it, l);
			res->failed += (size_t)it->failed;
		}
	}
	return 0;
}

int check_against_file(struct store *st, int64_t run, const char *path,
		       const struct check_limits *l, struct check_result *res)
{
	static struct modeset ref, got;
	int rc;

	ref.n = got.n = 0;
	if ((rc = load_golden(path, &ref, &res->what)) < 0)
		return rc;
	rc = strcmp(res->what, "peaks") == 0 ? store_foreach_peak(st, run, NULL, take_peak, &got)
	     : store_foreach_mode(st, run, take_mode, &got);
	return rc < 0 ? rc : compare(&ref, &got, l, res);
}

int check_against_run(struct store *st, int64_t a, int64_t b, const struct check_limits *l,
		      struct check_result *res)
{
	static struct modeset ref, got;
	int rc;

	ref.n = got.n = 0;
	res->what = "peaks";
	if ((rc = store_foreach_peak(st, a, NULL, take_peak, &ref)) < 0 ||
	    (rc = store_foreach_peak(st, b, NULL, take_peak, &got)) < 0)
		return rc;
	return compare(&ref, &got, l, res);
}

static const struct report_col check_cols[] = {
	{ "channel", REPORT_STR, "%-10s", NULL, NULL, 0 },
	{ "reference_hz", REPORT_NUM, "%14.2f", "%.4f", "reference [Hz]", 0 },
	{ "frequency_hz", REPORT_NUM, "%12.2f", "%.4f", "run [Hz]", 0 },
	{ "shift_percent", REPORT_NUM, "%+10.3f", "%.4f", "shift [%]", 0 },
	{ "reference_damping", REPORT_NUM, "%9.5f", "%.7g", "ref zeta", 0 },
	{ "damping_ratio", REPORT_NUM, "%9.5f", "%.7g", "zeta", 0 },
	{ "damping_change_percent", REPORT_NUM, "%+9.1f", "%.2f", "zeta [%]", 0 },
	{ "result", REPORT_STR, "  %s", NULL, "result", 0 },
};

void check_report(const struct check_result *res, enum report_fmt fmt, FILE *out)
{
	struct report_rows r;

	report_rows_begin(&r, out, fmt, check_cols, REPORT_N(check_cols));
	for (size_t i = 0; i < res->n; i++) {
		const struct check_item *it = &res->item[i];
		struct report_val v[] = {
			REPORT_STRV(it->channel[0] ? it->channel : NULL), REPORT_NUMV(it->f_ref),
			REPORT_NUMV(it->f), REPORT_NUMV(100 * (it->f - it->f_ref) / it->f_ref),
			REPORT_NUMV(it->zeta_ref), REPORT_NUMV(it->zeta),
			REPORT_NUMV(100 * (it->zeta - it->zeta_ref) / it->zeta_ref),
			REPORT_STRV(it->failed ? "FAIL" : "ok"),
		};

		report_row(&r, v);
	}
	report_rows_end(&r, "nothing to check");
}

void check_log_failures(const struct check_result *res)
{
	for (size_t i = 0; i < res->n; i++)
		if (res->item[i].failed)
			log_err("%s", res->item[i].why);
}

/* s with XML's five characters escaped. */
static void xml(FILE *f, const char *s)
{
	for (; *s; s++)
		switch (*s) {
		case '<': fputs("&lt;", f); break;
		case '>': fputs("&gt;", f); break;
		case '&': fputs("&amp;", f); break;
		case '"': fputs("&quot;", f); break;
		case '\'': fputs("&apos;", f); break;
		default: fputc(*s, f);
		}
}

int check_write_junit(const char *path, const char *name, const struct check_result *res)
{
	struct outfile o;
	int rc;

	if ((rc = outfile_open(&o, path, ".xml")) < 0)
		return rc;
	fprintf(o.f, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites>\n<testsuite name=\"");
	xml(o.f, name);
	fprintf(o.f, "\" tests=\"%zu\" failures=\"%zu\" errors=\"0\">\n", res->n, res->failed);
	for (size_t i = 0; i < res->n; i++) {
		const struct check_item *it = &res->item[i];
		char tc[96];

		snprintf(tc, sizeof(tc), "%s %.2f Hz", it->channel[0] ? it->channel : "mode", it->f_ref);
		fputs("  <testcase classname=\"", o.f);
		xml(o.f, name);
		fputs("\" name=\"", o.f);
		xml(o.f, tc);
		if (!it->failed) {
			fputs("\"/>\n", o.f);
			continue;
		}
		fputs("\">\n    <failure message=\"", o.f);
		xml(o.f, it->why);
		fputs("\"/>\n  </testcase>\n", o.f);
	}
	fputs("</testsuite>\n</testsuites>\n", o.f);
	return outfile_close(&o, true);
}

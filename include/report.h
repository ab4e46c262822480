/*
 * report.h - stored runs as text: aligned tables with units, JSON or CSV.
 *
 * report reads runs through store.h and writes them to a stdio stream, for
 * impactd's end-of-run summary and impactctl's queries, so both print the
 * same thing the same way. It computes nothing and never writes the store.
 *
 * Invariant: JSON output is one valid JSON document per call, with null for
 * unknown values (NaN never leaks into the text).
 */
#ifndef IMPACTD_REPORT_H
#define IMPACTD_REPORT_H

#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>

struct store;
struct store_filter;

enum report_fmt { REPORT_TABLE, REPORT_JSON, REPORT_CSV };

/* ---- rows: each row type described once, rendered three ways ------------ */

enum report_type { REPORT_STR, REPORT_INT, REPORT_NUM, REPORT_BOOL };

#define REPORT_NOTE 1u		/* table: after the row, only when not null, no header */
#define REPORT_NO_TABLE 2u	/* JSON and CSV only */

/* One column of a row type. */
struct report_col {
	const char *key;		/* JSON key and CSV header */
	enum report_type type;
	const char *table;		/* table format with its width: "%10.2f", "%-10s" */
	const char *csv;		/* CSV format of a number ("%.4f"); NULL: JSON's %.10g */
	const char *head;		/* table header; NULL: key */
	unsigned flags;			/* REPORT_NOTE, REPORT_NO_TABLE */
};

/* A value: s for REPORT_STR (NULL = null), i for INT and BOOL, d for NUM (NaN = null); null: any type. */
struct report_val {
	const char *s;
	long long i;
	double d;
	bool null;
};

/*
 * A list of rows being written: a table (a header line, aligned columns,
 * "-" for null), CSV (a header line, RFC 4180 quoting, empty for null) or
 * a JSON list of objects (null for null). Strings are escaped for each:
 * control characters never reach a terminal or break a line.
 */
struct report_rows {
	FILE *out;
	enum report_fmt fmt;
	const struct report_col *cols;
	size_t ncols;
	const char *indent;		/* table: before every line ("" by default) */
	int n;				/* rows written */
};

/* Begin a list of rows of cols [ncols] on out. */
void report_rows_begin(struct report_rows *r, FILE *out, enum report_fmt fmt,
		       const struct report_col *cols, size_t ncols);
/* One row: v [ncols], in the order of the columns. */
void report_row(struct report_rows *r, const struct report_val *v);
/* End the list; a table with no rows says none. */
void report_rows_end(struct report_rows *r, const char *none);
/* One row as a JSON object, not in a list. */
void report_object(FILE *out, const struct report_col *cols, size_t ncols,
		   const struct report_val *v);
/* Its members alone, "key": value, ..., for an object that nests more after them. */
void report_members(FILE *out, const struct report_col *cols, size_t ncols,
		    const struct report_val *v);
/* A string as a table shows it: control characters as '?'. */
void report_text(FILE *out, const char *fmt, const char *s);

#define REPORT_STRV(x) ((struct report_val){ .s = (x) })
#define REPORT_INTV(x) ((struct report_val){ .i = (x) })
#define REPORT_NUMV(x) ((struct report_val){ .d = (x) })
#define REPORT_NULLV ((struct report_val){ .null = true })
#define REPORT_N(cols) (sizeof(cols) / sizeof((cols)[0]))

/* Each returns 0, -ENOENT (no such run/channel/quantity: logged), or <0. */
int report_runs(struct store *st, const struct store_filter *f, enum report_fmt fmt, FILE *out);
int report_impacts(struct store *st, int64_t run, enum report_fmt fmt, FILE *out);
/*
 * The changes made to a run after it was stored (impactctl annotate),
 * oldest first, each table line after indent (NULL: none). Returns their
 * count or <0.
 */
int report_edits(struct store *st, int64_t run, enum report_fmt fmt, const char *indent, FILE *out);
int report_peaks(struct store *st, int64_t run, enum report_fmt fmt, FILE *out);
/*
 * A run's fitted modes (src/report_modes.c). Table and CSV: one row per
 * mode and channel; the table ends with each channel's fit figure. JSON, a
 * public contract: [{"n", "frequency_hz", "damping_ratio", "shape":
 * {CHANNEL: {"magnitude", "phase_deg"}, ...}, "quality" (the MPC),
 * "stable_orders", "source"}, ...].
 */
int report_modes(struct store *st, int64_t run, enum report_fmt fmt, FILE *out);
/*
 * One spectrum; quantity NULL picks accelerance_h1 when it exists, else
 * acceleration_spectrum (force_spectrum for the force channel). Band
 * [flo, fhi] in Hz.
 */
int report_spectrum(struct store *st, int64_t run, const char *channel, const char *quantity,
		    double flo, double fhi, enum report_fmt fmt, FILE *out);
/*
 * The complete provenance of a run: source and hash, program version,
 * sampling, window and decay, channels and sensitivities, hit verdicts and
 * the configuration snapshot.
 */
int report_show(struct store *st, int64_t run, enum report_fmt fmt, FILE *out);
/*
 * The quantity shown of a channel when none is asked for: its force
 * spectrum for a force channel, else accelerance_h1 when the run has it,
 * else its acceleration spectrum. A static name.
 */
struct store_channel;
const char *report_default_quantity(struct store *st, int64_t run, const struct store_channel *ch);
/* impactd's summary of a run: header, hit verdicts, peak table. */
int report_summary(struct store *st, int64_t run, enum report_fmt fmt, FILE *out);

#endif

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

#include <stdint.h>
#include <stdio.h>

struct store;
struct store_filter;

enum report_fmt { REPORT_TABLE, REPORT_JSON, REPORT_CSV };

/* Each returns 0, -ENOENT (no such run/channel/quantity: logged), or <0. */
int report_runs(struct store *st, const struct store_filter *f, enum report_fmt fmt, FILE *out);
int report_impacts(struct store *st, int64_t run, enum report_fmt fmt, FILE *out);
int report_peaks(struct store *st, int64_t run, enum report_fmt fmt, FILE *out);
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
/* impactd's summary of a run: header, hit verdicts, peak table. */
int report_summary(struct store *st, int64_t run, enum report_fmt fmt, FILE *out);

#endif

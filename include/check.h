/*
 * check.h - a run against a reference, for CI: its modes may not move.
 *
 * The reference is another stored run (diff) or a file a run's peaks or
 * modes were exported to earlier (impactctl peaks|modes RUN --json): a
 * "golden" run that pins a wheel type's modes. Each reference mode is
 * paired with the run's nearest one (per channel for peaks; fitted modes
 * have none) within the pairing tolerance, and fails when its frequency
 * moved by more than max_shift percent, its damping ratio changed by more
 * than max_damping percent (relative), or it has no partner. The golden
 * file is read with SQLite's JSON functions. It prints nothing and never
 * writes the store; check_write_junit writes the JUnit report CI systems
 * read.
 *
 * Invariant: a reference mode is judged once; the run's modes pair at
 * most once, closest pairs first (match.h).
 */
#ifndef IMPACTD_CHECK_H
#define IMPACTD_CHECK_H

#include <stddef.h>
#include <stdint.h>

#include "report.h"

struct store;

#define CHECK_MAX 1024			/* reference modes */

struct check_limits {
	double tol;			/* pairing tolerance, relative (0.05) */
	double max_shift;		/* [%] of the frequency; NaN: not checked */
	double max_damping;		/* [%] of the damping ratio; NaN: not checked */
};

/* One reference mode and what the run has for it. */
struct check_item {
	char channel[32];		/* "" for fitted modes */
	double f_ref, zeta_ref;		/* the reference's [Hz], ratio (NaN: none) */
	double f, zeta;			/* the run's partner, NaN when none */
	int failed;
	char why[160];			/* "" when it passed */
};

struct check_result {
	const char *what;		/* "peaks" or "modes" */
	size_t n, failed;
	struct check_item item[CHECK_MAX];
};

/*
 * Run `run` against the golden file at path (peaks or modes JSON): its
 * items, how many failed. 0, or a negative errno (logged: the file and
 * what is wrong in it, or the store's error).
 */
int check_against_file(struct store *st, int64_t run, const char *path,
		       const struct check_limits *l, struct check_result *res);
/* Run b against run a's peaks, channel by channel, as check_against_file. */
int check_against_run(struct store *st, int64_t a, int64_t b, const struct check_limits *l,
		      struct check_result *res);
/* The items as rows: reference, run, shift, damping change, verdict. */
void check_report(const struct check_result *res, enum report_fmt fmt, FILE *out);
/* Log one line per failed item, naming it. */
void check_log_failures(const struct check_result *res);
/*
 * The JUnit XML of res at path (suite: name; one test case per reference
 * mode), written whole or not at all. 0 or a negative errno (logged).
 */
int check_write_junit(const char *path, const char *name, const struct check_result *res);

#endif

/*
 * history.h - runs against runs: the peak shifts between two runs, and one
 * mode's frequency over a wheel's runs in time.
 *
 * It pairs stored peaks (match.c) and prints tables, JSON or CSV; it never
 * writes the store. Wear raises a wheel's frequencies (paper, Fig. 6): the
 * trend states the shift of each mode since the first run, in Hz and %.
 *
 * Invariant: only peaks (never antiresonances) of channels of the same name
 * are paired, each at most once, closest pairs first.
 */
#ifndef IMPACTD_HISTORY_H
#define IMPACTD_HISTORY_H

#include <stdint.h>
#include <stdio.h>

#include "report.h"

struct store;

/*
 * Pair the peaks of run a with those of run b, channel by channel, within
 * tol (relative), and report each shift b - a. Returns 0, -ENOENT (a run
 * does not exist; logged) or <0.
 */
int history_diff(struct store *st, int64_t a, int64_t b, double tol, enum report_fmt fmt,
		 FILE *out);

/*
 * The frequency of modes over the runs of wheel in time order, on channel:
 * the mode nearest near [Hz], or (near <= 0) every peak of the first run,
 * each followed from run to run within tol of where it was last seen.
 * Returns 0, -ENOENT (no run of that wheel, or no such peak; logged) or <0.
 */
int history_trend(struct store *st, const char *wheel, const char *channel, double near,
		  double tol, enum report_fmt fmt, FILE *out);

#endif

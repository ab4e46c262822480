/*
 * progress.h - one line of progress on a terminal, for long replays and
 * reprocessing: files, frames, hits and the rate.
 *
 * It draws on stderr only when stderr is a terminal, not with quiet, and
 * only once the work has gone on for PROGRESS_DELAY_S, redrawing the same
 * line (carriage return, erase to its end); progress_end erases it, so
 * what follows starts on a clean line. It computes nothing and knows no
 * run. One thread calls it.
 */
#ifndef IMPACTD_PROGRESS_H
#define IMPACTD_PROGRESS_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#define PROGRESS_DELAY_S 2.0	/* quicker work shows nothing */
#define PROGRESS_PERIOD_S 0.25	/* how often a caller should update */

struct progress {
	FILE *out;			/* stderr, or NULL: off */
	double t0;			/* [s] monotonic, at progress_begin */
	bool drawn;			/* a line is on the screen */
};

/* Where the work is. */
struct progress_state {
	size_t done, total;		/* files or runs finished, of */
	double fraction;		/* of the whole work done, 0..1 */
	uint64_t frames;		/* frames processed so far, all of them */
	long hits;			/* judged so far */
	double rate;			/* [Hz] the sample rate, for "x real time"; 0: none */
};

/* Start; quiet, or stderr not a terminal: everything below draws nothing. */
void progress_begin(struct progress *p, bool quiet);
/* Redraw the line with s, once PROGRESS_DELAY_S have passed. */
void progress_update(struct progress *p, const struct progress_state *s);
/* Erase the line, if one was drawn. */
void progress_end(struct progress *p);

#endif

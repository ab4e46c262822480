/*
 * view.h - one hit as a technician looks at it: every channel's time
 * signal and spectrum, and the running average, cut down for a screen.
 *
 * A record of block frames becomes VIEW_POINTS buckets per channel, each
 * its minimum and maximum (so a clipped top or a second impact survives
 * the decimation); a spectrum from 0 to fmax becomes VIEW_POINTS buckets,
 * each its largest line. view_write_json prints it as one JSON object for
 * the control socket (and the page that reads it). It computes no spectrum
 * and reads no store: the caller hands over the record and the amplitude
 * spectra. Pure; any thread, on its own struct.
 */
#ifndef IMPACTD_VIEW_H
#define IMPACTD_VIEW_H

#include <stddef.h>
#include <stdio.h>

#define VIEW_POINTS 256			/* buckets per channel and curve */
#define VIEW_MAX_CHANNELS 16		/* = CFG_MAX_CHANNELS */

struct view {
	int index;			/* the hit, 1-based */
	const char *verdict;		/* its verdict's name ("accepted", "double_hit", ...) */
	double time_s;			/* its trigger time [s] */
	double ratio, second_ms;	/* double-hit ratio and delay [ms], NaN when none */
	double rate;			/* [Hz] */
	size_t block, pre;		/* frames of the record, of them before the trigger */
	double df, fmax;		/* [Hz] the spectra's line spacing and the span shown */
	size_t nch;
	const char *name[VIEW_MAX_CHANNELS];	/* borrowed */
	const char *unit[VIEW_MAX_CHANNELS];	/* the spectrum's unit, borrowed */
	double peak_fraction[VIEW_MAX_CHANNELS];	/* max |x| over full scale; NaN unknown */
	float lo[VIEW_MAX_CHANNELS][VIEW_POINTS], hi[VIEW_MAX_CHANNELS][VIEW_POINTS];
	float hit[VIEW_MAX_CHANNELS][VIEW_POINTS];	/* this hit's amplitude spectrum */
	float avg[VIEW_MAX_CHANNELS][VIEW_POINTS];	/* the running average's; NaN when none */
};

/*
 * Channel ch of rec [block] into the envelope lo/hi, and of the amplitude
 * spectra hit and avg (avg may be NULL) [nb lines at df] into their
 * buckets up to fmax. The scalars of v must be set before.
 */
void view_fill(struct view *v, size_t ch, const float *rec, const double *hit, const double *avg,
	       size_t nb);

/* v as one JSON object, without a newline: its members "index", ..., "channels": [...]. */
void view_write_json(FILE *out, const struct view *v);

#endif

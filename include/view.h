/*
 * view.h - one hit as a technician looks at it: every channel's time
 * signal and spectrum, and the running average, cut down for a screen.
 *
 * A record of block frames becomes VIEW_POINTS buckets per channel, each
 * its minimum and maximum (so a clipped top or a second impact survives
 * the decimation); a spectrum from 0 to fmax becomes VIEW_POINTS buckets,
 * each its largest line (the coherence: its smallest). With the running
 * average come its peaks and antiresonances, with a hammer its H1, the
 * coherence and the force spectrum's usable band (where it has fallen 10
 * dB below its top), and the model's predicted frequencies. view_write_json
 * prints it as one JSON object for the control socket (and the page that
 * reads it). It computes no spectrum, finds no peak and reads no store: the
 * caller hands over the record, the spectra and what was found. Pure; any
 * thread, on its own struct.
 */
#ifndef IMPACTD_VIEW_H
#define IMPACTD_VIEW_H

#include <stddef.h>
#include <stdio.h>

#define VIEW_POINTS 256			/* buckets per channel and curve */
#define VIEW_MAX_CHANNELS 16		/* = CFG_MAX_CHANNELS */
#define VIEW_PEAKS 32			/* peaks and antiresonances shown per channel */
#define VIEW_PREDICTIONS 32		/* model frequencies shown */

/* A peak or antiresonance of the average (peaks.h's, for a screen). */
struct view_peak {
	int antiresonance;		/* 1: an antiresonance, 0: a peak */
	double frequency;		/* [Hz] */
	double level_db;		/* 20 log10 of the magnitude */
	double damping;			/* ratio, NaN when none */
};

/* A frequency the model predicts. */
struct view_prediction {
	int axial;			/* 1 axial, 0 radial */
	int n;				/* mode number */
	double frequency;		/* [Hz] */
};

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
	int force_ch;					/* the hammer's channel, or -1 */
	int frf;					/* h1 and coh are set (a hammer) */
	float h1[VIEW_MAX_CHANNELS][VIEW_POINTS];	/* |H1| of the average; NaN none/the force */
	float coh[VIEW_MAX_CHANNELS][VIEW_POINTS];	/* its coherence; NaN none/the force */
	struct view_peak peak[VIEW_MAX_CHANNELS][VIEW_PEAKS];	/* of |H1|, else the average */
	size_t npeaks[VIEW_MAX_CHANNELS];
	double band_hz;			/* the force's usable band [Hz]; NaN without a hammer */
	struct view_prediction pred[VIEW_PREDICTIONS];
	size_t npred;
};

/*
 * Channel ch of rec [block] into the envelope lo/hi, and of the amplitude
 * spectra hit and avg (avg may be NULL) [nb lines at df] into their
 * buckets up to fmax. The scalars of v must be set before.
 */
void view_fill(struct view *v, size_t ch, const float *rec, const double *hit, const double *avg,
	       size_t nb);

/*
 * Channel ch's |H1| h1 and coherence coh [nb] (the running average's) into
 * their buckets; sets v->frf.
 */
void view_fill_frf(struct view *v, size_t ch, const double *h1, const double *coh, size_t nb);
/*
 * The force channel's average amplitude a [nb]: v->band_hz, the first
 * frequency above its top where it is 10 dB below it (NaN: it never is,
 * up to fmax).
 */
void view_fill_band(struct view *v, const double *a, size_t nb);

/* v as one JSON object, without a newline: its members "index", ..., "channels": [...]. */
void view_write_json(FILE *out, const struct view *v);

#endif

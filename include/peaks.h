/*
 * peaks.h - resonance peaks and antiresonances of one magnitude spectrum.
 *
 * A peak is a local maximum of the spectrum in dB whose prominence (its
 * height above the higher of the two lowest points that separate it from
 * higher ground, as scipy defines it) is at least `prominence_db`, that
 * stands PEAKS_NOISE_MARGIN_DB above the noise floor, and whose power over
 * its base exceeds PEAKS_NOISE_EXCESS times the noise power (a few averages
 * of noise riding on a smooth response make bumps; a mode dwarfs them). A
 * bump whose half-power bandwidth means an apparent damping ratio above
 * PEAKS_MAX_DAMPING is no resonance and is not listed. An antiresonance is
 * the deepest point between two neighbouring peaks, at least prominence_db
 * below the lower of them and PEAKS_ANTI_MARGIN_DB above the floor. The
 * frequency is refined by a parabola through the three bins in dB. The
 * damping ratio comes from the half-power bandwidth, corrected for the
 * exponential window (ISO 7626-5 Annex A: zeta = zeta_measured - a/omega).
 * Pure: it does not compute spectra or know channels.
 *
 * Invariant: results are sorted by frequency; a peak's damping is NaN
 * whenever its bandwidth is not resolved (under PEAKS_MIN_BW_BINS bins, a
 * half-power point outside the band or past a neighbouring peak, or a
 * corrected value <= 0).
 */
#ifndef IMPACTD_PEAKS_H
#define IMPACTD_PEAKS_H

#include <stddef.h>

#define PEAKS_NOISE_MARGIN_DB 10.0	/* peak above the noise floor */
#define PEAKS_ANTI_MARGIN_DB 3.0	/* antiresonance above the noise floor */
#define PEAKS_MIN_BW_BINS 3.0		/* half-power bandwidth needed for a damping ratio */
#define PEAKS_NOISE_EXCESS 20.0		/* power over the base, in units of the noise power */
#define PEAKS_MAX_DAMPING 0.1		/* apparent damping above which a bump is no resonance */

enum peaks_kind { PEAKS_PEAK, PEAKS_ANTI };

struct peaks_item {
	enum peaks_kind kind;
	size_t bin;		/* bin of the local extreme */
	double frequency;	/* [Hz], interpolated */
	double level_db;	/* 20 log10 of the magnitude, interpolated */
	double prominence_db;	/* [dB] */
	double damping;		/* damping ratio zeta, or NaN (peaks only; NaN for antiresonances) */
};

struct peaks_params {
	double df;		/* bin spacing [Hz] */
	double fmin, fmax;	/* [Hz] search band */
	double prominence_db;	/* > 0 */
	double decay_rate;	/* exponential window rate a [1/s], 0 for none */
};

/*
 * Find peaks and antiresonances of mag [size: nbins] (linear magnitude),
 * with the noise floor floor_ [size: nbins] (same units; NULL = none).
 * out: caller-owned [size: max]. Returns the number of items written
 * (peaks and antiresonances together, sorted by frequency), or -EINVAL.
 * Needs no allocation: the dB values are computed on the fly.
 */
int peaks_find(const double *mag, const double *floor_, size_t nbins,
	       const struct peaks_params *p, struct peaks_item *out, size_t max);

#endif
